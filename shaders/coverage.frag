// MSAA coverage pass (renderer/gl/msaa.py): which surface each coverage sample sees, as the key
// the resolve matches against the shaded pixels' geometry target: the depth along the view axis
// and the normal the main pass starts from (before normal maps), in one float (coverage_key);
// 0 where a sample sees nothing.
#include "common.glsl"
in vec3 v_position;
in vec3 v_normal;
uniform vec3 u_eye;
uniform vec3 u_view_forward;
uniform bool u_double_sided;
layout(location = 0) out float out_key;

void main() {
    vec3 n = interpolated_normal(v_position, v_normal, u_eye);
    if (u_double_sided && dot(n, u_eye - v_position) < 0.0) n = -n;
    out_key = coverage_key(dot(v_position - u_eye, u_view_forward), n);
}
