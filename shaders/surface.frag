// Main pass: ambient + the surface model (luces_shade, docs/shaders.md) summed over the light block.
#include "common.glsl"
#include "lights.glsl"
#include "contract.glsl"
#include "luces/surface_model.glsl"
#ifdef LIGHT_AREA_SHAPES
#include "area_lights.glsl"
#endif
#ifdef SHADOWS
#include "shadows.glsl"
#endif
#ifdef SH_LIGHTING
#ifdef SH_PER_VERTEX
in vec3 v_sh_irradiance;
in vec3 v_sh_irradiance_back;
#else
#include "sh.glsl"
#endif
#endif
#ifdef SH_SHADOWED
uniform bool u_has_transfer;
in vec3 v_transfer_irradiance;
in vec3 v_transfer_irradiance_back;
#endif

in vec3 v_position;
in vec3 v_normal;
#ifdef VERTEX_COLOR
in vec3 v_color;  // displayColor: multiplies the material's diffuse colour
#endif
#ifdef TEXTURES
#include "textures.glsl"
in vec2 v_uv;
in vec4 v_tangent;
// The material's UsdPreviewSurface inputs as authored: the textured ones are replaced per pixel,
// then mapped to kd, ks and the exponent as renderer/scene/shading.py maps them (preview_terms).
uniform vec3 u_diffuse_color;
uniform vec3 u_specular_color;
uniform float u_metallic;
uniform bool u_specular_workflow;
#endif

uniform vec3 u_eye;
uniform vec3 u_kd;
uniform vec3 u_ks;
uniform float u_exponent;
uniform float u_roughness;
uniform vec3 u_emissive;
uniform vec3 u_ambient;       // scene ambient + constant dome radiance
uniform float u_exposure_scale;  // the camera's exposure (UsdGeomCamera), on the beauty only
uniform bool u_double_sided;  // single-sided surfaces are back-face culled by GL state instead
#ifdef LIGHT_LINKING
uniform uvec4 u_unlinked;  // bit i: the light in slot i does not light this draw (collection:lightLink)
#endif

layout(location = 0) out vec4 out_color;
#ifdef SHADOW_AOV_TARGETS
layout(location = 1) out vec4 out_shadow[SHADOW_AOV_TARGETS];  // 4 lights' visibility per target
#endif
#ifdef GEOMETRY_AOV_LOCATION
// Geometry AOVs: world-space shading normal (N.X N.Y N.Z) and camera depth along the view axis (Z).
layout(location = GEOMETRY_AOV_LOCATION) out vec4 out_geometry;
uniform vec3 u_view_forward;
#endif

#ifdef SHADOW_AOV_TARGETS
float shadow_aov[4 * SHADOW_AOV_TARGETS];  // each shadowed light's visibility, by AOV channel
#endif

// Adds light i's reflected radiance, from the surface model, to `color`.
void add_light(int i, bool shadowed, Surface s, inout vec3 color) {
#ifdef LIGHT_LINKING
    if ((u_unlinked[i >> 5] & (1u << uint(i & 31))) != 0u) return;
#endif
    LightSample l;
    l.index = i;
    l.irradiance = light_incident(i, s.position, l.to_light);
    l.n_dot_l = dot(s.normal, l.to_light);
    l.cosine_irradiance = l.irradiance * max(l.n_dot_l, 0.0);
    l.solid_angle = 0.0;
    l.lobe_scale = 1.0;
#ifdef LIGHT_AREA_SHAPES
    area_light(i, s, l);  // an area emitter's integral replaces the point-like values
#endif
    l.visibility = 1.0;
#ifdef SHADOWS
    if (shadowed) {
        // Only where the light arrives: outside cones and on back faces the lookup is skipped.
        vec3 arriving = l.cosine_irradiance + (l.n_dot_l > 0.0 ? l.irradiance : vec3(0.0));
        bool lit = max(arriving.r, max(arriving.g, arriving.b)) > 0.0;
        l.visibility = lit ? shadow_visibility(i, s.position, s.normal, max(l.n_dot_l, 0.0)) : 0.0;
#ifdef SHADOW_AOV_TARGETS
        if (lights[i].shadow_info.y >= 0.0) shadow_aov[int(lights[i].shadow_info.y)] = l.visibility;
#endif
        vec3 shadowing = mix(lights[i].shadow_color.rgb, vec3(1.0), l.visibility);
        l.irradiance *= shadowing;
        l.cosine_irradiance *= shadowing;
    }
#endif
    l.diffuse = lights[i].color_diffuse.a;
    l.specular = lights[i].cone.z;
    color += luces_shade(s, l);
}

// Lights first .. end-1. `first` and `unrolled` are constants at each call, so the first lights get
// indices the compiler knows, which a CPU rasterizer reads once per draw instead of gathering them
// per pixel. The last planned light, and any a script adds (no recompile), go to a do-while loop:
// a CPU rasterizer runs a loop body once more than a for loop's trip count, a do-while's exactly.
// No `i < end` guard: past `end` the block holds zeros (renderer/gl/light_block.py), and a zero
// record adds exactly 0, so when fewer lights are on than planned nothing is masked.
void add_lights(int first, int unrolled, int end, bool shadowed, Surface s, inout vec3 color) {
    for (int k = 0; k < unrolled - 1; ++k) add_light(first + k, shadowed, s, color);
    int i = first + max(unrolled - 1, 0);
    do {
        add_light(i, shadowed, s, color);
    } while (++i < end);
}

void main() {
    vec3 n = interpolated_normal(v_position, v_normal, u_eye);
    vec3 to_eye = normalize(u_eye - v_position);
    bool back_side = u_double_sided && dot(n, to_eye) < 0.0;
#ifdef TEXTURES
    if (slot_on(SLOT_NORMAL)) n = mapped_normal(n, v_tangent, v_uv);
#endif
    if (back_side) n = -n;

#ifdef TEXTURES
    vec3 diffuse = slot_on(SLOT_DIFFUSE_COLOR)
        ? slot_rgb(sample_slot(u_texture_diffuse_color, SLOT_DIFFUSE_COLOR, v_uv), SLOT_DIFFUSE_COLOR) : u_diffuse_color;
    vec3 specular = slot_on(SLOT_SPECULAR_COLOR)
        ? slot_rgb(sample_slot(u_texture_specular_color, SLOT_SPECULAR_COLOR, v_uv), SLOT_SPECULAR_COLOR)
        : u_specular_color;
    float metallic = slot_on(SLOT_METALLIC)
        ? slot_float(sample_slot(u_texture_metallic, SLOT_METALLIC, v_uv), SLOT_METALLIC) : u_metallic;
    float roughness = slot_on(SLOT_ROUGHNESS)
        ? slot_float(sample_slot(u_texture_roughness, SLOT_ROUGHNESS, v_uv), SLOT_ROUGHNESS) : u_roughness;
    vec3 kd, ks;
    float exponent;
    preview_terms(diffuse, specular, metallic, roughness, u_specular_workflow, kd, ks, exponent);
    vec3 emissive = slot_on(SLOT_EMISSIVE_COLOR) ? max(slot_rgb(sample_slot(u_texture_emissive_color,
        SLOT_EMISSIVE_COLOR, v_uv), SLOT_EMISSIVE_COLOR), vec3(0.0)) : u_emissive;
    // UsdPreviewSurface occlusion darkens the indirect light only: the ambient and SH terms
    float occlusion = slot_on(SLOT_OCCLUSION) ? clamp(slot_float(sample_slot(u_texture_occlusion,
        SLOT_OCCLUSION, v_uv), SLOT_OCCLUSION), 0.0, 1.0) : 1.0;
    roughness = clamp(roughness, 0.0, 1.0);
#else
    vec3 kd = u_kd, ks = u_ks, emissive = u_emissive;
    float exponent = u_exponent, roughness = u_roughness;
    const float occlusion = 1.0;
#endif
#ifdef VERTEX_COLOR
    kd *= v_color;
#endif
    vec3 color = emissive + kd * u_ambient * occlusion;
#ifdef SH_LIGHTING
#ifdef SH_PER_VERTEX
    vec3 sh_e = back_side ? v_sh_irradiance_back : v_sh_irradiance;
#else
    vec3 sh_e = sh_irradiance(n);
#endif
#ifdef SH_SHADOWED
    if (u_has_transfer) sh_e = back_side ? v_transfer_irradiance_back : v_transfer_irradiance;
#endif
    color += kd * (sh_e / PI) * occlusion;
#endif
#ifdef SHADOW_AOV_TARGETS
    for (int i = 0; i < 4 * SHADOW_AOV_TARGETS; ++i) shadow_aov[i] = 1.0;
#endif
#ifdef TEXTURES
    vec2 uv = v_uv;
#else
    const vec2 uv = vec2(0.0);
#endif
    Surface s = Surface(v_position, n, to_eye, dot(n, to_eye), kd, ks, exponent, roughness, uv);
#ifdef SHADOWS
    // The shadowed slots end at light_count.y, read at run time: a shadow a script creates on a
    // light moves that light into the shadowed group without a recompile.
    int shadowed_end = light_count.y;
    add_lights(0, UNROLLED_SHADOWED, shadowed_end, true, s, color);
#else
    const int shadowed_end = 0;  // no shadow code, no shadowed slot: the unshadowed indices stay constant
#endif
    add_lights(shadowed_end, UNROLLED_LIGHTS, light_count.x, false, s, color);
    out_color = vec4(color * u_exposure_scale, 1.0);
#ifdef GEOMETRY_AOV_LOCATION
    out_geometry = vec4(n, dot(v_position - u_eye, u_view_forward));
#endif
#ifdef SHADOW_AOV_TARGETS
    for (int i = 0; i < SHADOW_AOV_TARGETS; ++i)
        out_shadow[i] = vec4(shadow_aov[4 * i], shadow_aov[4 * i + 1], shadow_aov[4 * i + 2], shadow_aov[4 * i + 3]);
#endif
}
