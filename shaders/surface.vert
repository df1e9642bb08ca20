// Main pass: world-space position and normal for per-pixel lighting.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;

#ifdef INSTANCED
// An instance group's draw: each instance's model matrix from its instance buffer (divisor 1,
// renderer/gl/geometry.py); the normal matrix is its inverse transpose, scaled to stretch by at
// most 1 as renderer/gl/main_pass.py scales the uniform one.
in mat4 in_model;
#define u_model in_model
#else
uniform mat4 u_model;
uniform mat3 u_normal_matrix;
#endif
uniform mat4 u_view_projection;

out vec3 v_position;
out vec3 v_normal;
#ifdef VERTEX_COLOR
layout(location = 8) in vec3 in_color;  // displayColor (renderer/gl/geometry.py: white where a mesh has none)
out vec3 v_color;
#endif
#ifdef TEXTURES
layout(location = 9) in vec2 in_uv;        // texture coordinates (renderer/gl/geometry.py: 0 where a mesh has none)
layout(location = 10) in vec4 in_tangent;  // object-space tangent along +u, w: handedness
out vec2 v_uv;
out vec4 v_tangent;  // world space
#endif
#ifdef SH_PER_VERTEX
#include "sh.glsl"
out vec3 v_sh_irradiance;       // Gouraud SH, as the original design evaluated it
out vec3 v_sh_irradiance_back;  // ... for the back of a double-sided surface
uniform bool u_double_sided;
#endif
#ifdef SH_SHADOWED
// Shadowed SH: precomputed per-vertex transfer T_k (renderer/sh_transfer.py) against the dome's
// world-space radiance coefficients L_k: E = sum_k T_k L_k.
// Double-sided surfaces carry a second transfer vector for their back side.
layout(location = 2) in vec3 in_transfer0;
layout(location = 3) in vec3 in_transfer1;
layout(location = 4) in vec3 in_transfer2;
layout(location = 5) in vec3 in_transfer_back0;
layout(location = 6) in vec3 in_transfer_back1;
layout(location = 7) in vec3 in_transfer_back2;
#include "generated/SHRadianceBlock.glsl"
uniform bool u_has_transfer;
out vec3 v_transfer_irradiance;
out vec3 v_transfer_irradiance_back;

vec3 transferred(vec3 t0, vec3 t1, vec3 t2) {
    float t[9] = float[](t0.x, t0.y, t0.z, t1.x, t1.y, t1.z, t2.x, t2.y, t2.z);
    vec3 e = vec3(0.0);
    for (int k = 0; k < 9; ++k) e += t[k] * sh_radiance[k].rgb;
    return max(e, vec3(0.0));
}
#endif

void main() {
#ifdef INSTANCED
    mat3 u_normal_matrix = transpose(inverse(mat3(in_model)));
    u_normal_matrix /= sqrt(dot(u_normal_matrix[0], u_normal_matrix[0]) + dot(u_normal_matrix[1], u_normal_matrix[1])
                            + dot(u_normal_matrix[2], u_normal_matrix[2]));
#endif
    vec4 world = u_model * vec4(in_position, 1.0);
    v_position = world.xyz;
    v_normal = u_normal_matrix * in_normal;
#ifdef VERTEX_COLOR
    v_color = in_color;
#endif
#ifdef TEXTURES
    v_uv = in_uv;
    mat3 linear = mat3(u_model);
    // a mirroring transform turns the frame's handedness (the normal matrix keeps the normal outward)
    v_tangent = vec4(linear * in_tangent.xyz, determinant(linear) < 0.0 ? -in_tangent.w : in_tangent.w);
#endif
#ifdef SH_PER_VERTEX
    v_sh_irradiance = sh_irradiance(normalize(v_normal));
    v_sh_irradiance_back = u_double_sided ? sh_irradiance(-normalize(v_normal)) : vec3(0.0);
#endif
#ifdef SH_SHADOWED
    v_transfer_irradiance = u_has_transfer ? transferred(in_transfer0, in_transfer1, in_transfer2) : vec3(0.0);
    v_transfer_irradiance_back = u_has_transfer
        ? transferred(in_transfer_back0, in_transfer_back1, in_transfer_back2) : vec3(0.0);
#endif
    gl_Position = u_view_projection * world;
}
