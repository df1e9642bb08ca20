// Four hard-coded point lights, Lambert only, no cones, no specular, no light block.
in vec3 v_position;
in vec3 v_normal;
uniform vec3 u_light_position[4];
uniform vec3 u_light_intensity[4];
uniform vec3 u_albedo;
layout(location = 0) out vec4 out_color;
void main() {
    vec3 n = normalize(v_normal);
    vec3 c = vec3(0.0);
    for (int i = 0; i < 4; ++i) {
        vec3 d = u_light_position[i] - v_position;
        float r2 = dot(d, d);
        c += u_light_intensity[i] * max(dot(n, d * inversesqrt(r2)), 0.0) / r2;
    }
    out_color = vec4(c * u_albedo / 3.14159265, 1.0);
}
