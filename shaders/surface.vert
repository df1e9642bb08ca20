// Main pass: world-space position and normal for per-pixel lighting.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;

uniform mat4 u_model;
uniform mat3 u_normal_matrix;
uniform mat4 u_view_projection;

out vec3 v_position;
out vec3 v_normal;
#ifdef SH_PER_VERTEX
#include "sh.glsl"
out vec3 v_sh_irradiance;  // Gouraud SH, as the original design evaluated it
#endif

void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    v_position = world.xyz;
    v_normal = u_normal_matrix * in_normal;
#ifdef SH_PER_VERTEX
    v_sh_irradiance = sh_irradiance(normalize(v_normal));
#endif
    gl_Position = u_view_projection * world;
}
