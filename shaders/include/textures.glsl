// Material textures (UsdUVTexture, docs/textures.md), compiled only in the TEXTURES variant.
// Each UsdPreviewSurface input a texture may drive has a slot: its own sampler, and the slot's
// entries in the arrays below (renderer/gl/main_pass.py writes them per material).
#define SLOT_DIFFUSE_COLOR 0
#define SLOT_EMISSIVE_COLOR 1
#define SLOT_ROUGHNESS 2
#define SLOT_METALLIC 3
#define SLOT_SPECULAR_COLOR 4
#define SLOT_OPACITY 5
#define SLOT_OCCLUSION 6
#define SLOT_NORMAL 7
#define TEXTURE_SLOTS 8

uniform sampler2D u_texture_diffuse_color;
uniform sampler2D u_texture_emissive_color;
uniform sampler2D u_texture_roughness;
uniform sampler2D u_texture_metallic;
uniform sampler2D u_texture_specular_color;
uniform sampler2D u_texture_occlusion;
uniform sampler2D u_texture_normal;
uniform ivec4 u_tex_mode[TEXTURE_SLOTS];   // (on, channel: 0 rgb 1 r 2 g 3 b 4 a, wrapS, wrapT: 0 repeat 1 mirror 2 clamp 3 black)
uniform vec4 u_tex_st_s[TEXTURE_SLOTS];    // xyz: UsdTransform2d's row for s (st' = M (st, 1)); w: UDIM columns
uniform vec4 u_tex_st_t[TEXTURE_SLOTS];    // ... for t; w: UDIM rows (1, 1 for a single file)
uniform vec4 u_tex_scale[TEXTURE_SLOTS];
uniform vec4 u_tex_bias[TEXTURE_SLOTS];

// One coordinate wrapped by `mode`; `outside` set where "black" leaves the image. Repeat is left
// to the GL's REPEAT wrap, which filters across the seam; clamp stops half a texel inside.
float wrap_coordinate(float x, int mode, float half_texel, inout bool outside) {
    if (mode == 1) {
        float m = mod(x, 2.0);
        return m > 1.0 ? 2.0 - m : m;
    }
    if (mode >= 2) {
        if (mode == 3 && (x < 0.0 || x > 1.0)) outside = true;
        return clamp(x, half_texel, 1.0 - half_texel);
    }
    return x;
}

// texel * scale + bias of slot k at texture coordinates st. Gradients come from the unwrapped
// coordinates, so mip selection is the same on both sides of a wrap or a UDIM tile edge.
vec4 sample_slot(sampler2D tex, int k, vec2 st) {
    vec3 p = vec3(st, 1.0);
    vec2 uv = vec2(dot(u_tex_st_s[k].xyz, p), dot(u_tex_st_t[k].xyz, p));
    vec2 grid = vec2(u_tex_st_s[k].w, u_tex_st_t[k].w);
    vec2 dx = dFdx(uv) / grid, dy = dFdy(uv) / grid;
    vec2 half_texel = 0.5 * grid / vec2(textureSize(tex, 0));
    bool outside = false;
    if (grid.x * grid.y > 1.0) {  // UDIM: tile 1001 + col + 10 row at [col, col+1) x [row, row+1)
        vec2 tile = floor(uv);
        outside = any(lessThan(tile, vec2(0.0))) || any(greaterThanEqual(tile, grid));
        uv = (tile + clamp(uv - tile, half_texel, 1.0 - half_texel)) / grid;
    } else {
        uv = vec2(wrap_coordinate(uv.x, u_tex_mode[k].z, half_texel.x, outside),
                  wrap_coordinate(uv.y, u_tex_mode[k].w, half_texel.y, outside));
    }
    vec4 texel = outside ? vec4(0.0) : textureGrad(tex, uv, dx, dy);
    return texel * u_tex_scale[k] + u_tex_bias[k];
}

// The UsdUVTexture output a slot's input reads: rgb, or one channel (spread over rgb for a colour).
vec3 slot_rgb(vec4 v, int k) {
    int c = u_tex_mode[k].y;
    return c == 0 ? v.rgb : vec3(v[c - 1]);
}

float slot_float(vec4 v, int k) {
    int c = u_tex_mode[k].y;
    return c == 0 ? v.r : v[c - 1];
}

bool slot_on(int k) { return u_tex_mode[k].x != 0; }

// A tangent-space normal (the slot's value, already scaled and biased to -1..1 as the spec asks)
// turned into world space by the frame of the interpolated normal n and tangent t (w: handedness).
vec3 mapped_normal(vec3 n, vec4 t, vec2 st) {
    vec3 tangent = t.xyz - n * dot(n, t.xyz);
    if (dot(tangent, tangent) < 1e-12) return n;  // no tangent frame (no UVs): the normal as it is
    tangent = normalize(tangent);
    vec3 bitangent = cross(n, tangent) * (t.w < 0.0 ? -1.0 : 1.0);
    vec3 m = sample_slot(u_texture_normal, SLOT_NORMAL, st).xyz;
    vec3 world = tangent * m.x + bitangent * m.y + n * m.z;
    return dot(world, world) > 1e-12 ? normalize(world) : n;
}

// The UsdPreviewSurface mapping of renderer/scene/shading.py (surface_terms), per pixel: kd, ks
// and the Blinn-Phong exponent from diffuseColor, specularColor, metallic and roughness.
void preview_terms(vec3 diffuse, vec3 specular, float metallic, float roughness, bool specular_workflow,
                   out vec3 kd, out vec3 ks, out float exponent) {
    diffuse = max(diffuse, vec3(0.0));
    if (specular_workflow) {
        kd = diffuse;
        ks = max(specular, vec3(0.0));
    } else {
        float m = clamp(metallic, 0.0, 1.0);
        kd = diffuse * (1.0 - m);
        ks = vec3(0.04 * (1.0 - m)) + diffuse * m;
    }
    float r = clamp(roughness, 0.0, 1.0);
    float alpha = clamp(r * r, 1e-3, 1.0);
    exponent = 2.0 / (alpha * alpha) - 2.0;
}
