// Main pass: ambient + per-pixel diffuse and (Blinn-)Phong specular summed over the light block.
#include "common.glsl"
#include "lights.glsl"
#include "brdf.glsl"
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

uniform vec3 u_eye;
uniform vec3 u_kd;
uniform vec3 u_ks;
uniform float u_exponent;
uniform vec3 u_emissive;
uniform vec3 u_ambient;       // scene ambient + constant dome radiance
uniform bool u_double_sided;  // single-sided surfaces are back-face culled by GL state instead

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

// Diffuse and specular of lights first .. end-1. `shadowed` is a constant at each call: the lights
// without a shadow map get a loop without the shadow lookup (a CPU rasterizer would run it anyway).
vec3 direct_lighting(int first, int end, bool shadowed, vec3 n, vec3 to_eye) {
    vec3 sum = vec3(0.0);
    for (int i = first; i < end; ++i) {
        vec3 to_light;
        vec3 irradiance = incident(i, v_position, to_light);
        float n_dot_l = dot(n, to_light);
#ifdef SHADOWS
        if (shadowed) {
            // Only where the light arrives: outside cones and on back faces the lookup is skipped.
            bool lit = n_dot_l > 0.0 && max(irradiance.r, max(irradiance.g, irradiance.b)) > 0.0;
            float visibility = lit ? shadow_visibility(i, v_position, n, n_dot_l) : 0.0;
#ifdef SHADOW_AOV_TARGETS
            if (lights[i].shadow_info.y >= 0.0) shadow_aov[int(lights[i].shadow_info.y)] = visibility;
#endif
            irradiance *= mix(lights[i].shadow_color.rgb, vec3(1.0), visibility);
        }
#endif
        if (n_dot_l <= 0.0) continue;
        vec3 diffuse = lights[i].color_diffuse.a * u_kd * (n_dot_l / PI);
        vec3 specular = lights[i].cone.z * u_ks * specular_lobe(n, to_light, to_eye, u_exponent);
        sum += (diffuse + specular) * irradiance;
    }
    return sum;
}

void main() {
    // Interpolated normals can cancel (vertex normals +Y and -Y): fall back to the facet's own.
    float normal_length = length(v_normal);
    vec3 facet = normalize(cross(dFdx(v_position), dFdy(v_position)));
    if (dot(facet, u_eye - v_position) < 0.0) facet = -facet;
    vec3 n = normal_length > 1e-4 ? v_normal / normal_length : facet;  // unit normals, float32 interpolation
    vec3 to_eye = normalize(u_eye - v_position);
    bool back_side = u_double_sided && dot(n, to_eye) < 0.0;
    if (back_side) n = -n;

    vec3 color = u_emissive + u_kd * u_ambient;
#ifdef SH_LIGHTING
#ifdef SH_PER_VERTEX
    vec3 sh_e = back_side ? v_sh_irradiance_back : v_sh_irradiance;
#else
    vec3 sh_e = sh_irradiance(n);
#endif
#ifdef SH_SHADOWED
    if (u_has_transfer) sh_e = back_side ? v_transfer_irradiance_back : v_transfer_irradiance;
#endif
    color += u_kd * (sh_e / PI);
#endif
#ifdef SHADOW_AOV_TARGETS
    for (int i = 0; i < 4 * SHADOW_AOV_TARGETS; ++i) shadow_aov[i] = 1.0;
#endif
    color += direct_lighting(0, light_count.y, false, n, to_eye);
#ifdef SHADOWS
    color += direct_lighting(light_count.y, light_count.x, true, n, to_eye);
#endif
    out_color = vec4(color, 1.0);
#ifdef GEOMETRY_AOV_LOCATION
    out_geometry = vec4(n, dot(v_position - u_eye, u_view_forward));
#endif
#ifdef SHADOW_AOV_TARGETS
    for (int i = 0; i < SHADOW_AOV_TARGETS; ++i)
        out_shadow[i] = vec4(shadow_aov[4 * i], shadow_aov[4 * i + 1], shadow_aov[4 * i + 2], shadow_aov[4 * i + 3]);
#endif
}
