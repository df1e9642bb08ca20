// Benchmark floor: the cheapest per-pixel lighting of the same triangles (see render_bench.py).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
uniform mat4 u_model;
uniform mat4 u_view_projection;
out vec3 v_position;
out vec3 v_normal;
void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    v_position = world.xyz;
    v_normal = mat3(u_model) * in_normal;
    gl_Position = u_view_projection * world;
}
