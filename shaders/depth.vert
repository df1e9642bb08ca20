// Shadow pass: positions only, into one tile of the shadow atlas.
layout(location = 0) in vec3 in_position;

#ifdef INSTANCED
in mat4 in_model;  // an instance group's draw: per instance, from its instance buffer (renderer/gl/geometry.py)
#define u_model in_model
#else
uniform mat4 u_model;
#endif
uniform mat4 u_light_view_projection;

void main() {
    gl_Position = u_light_view_projection * (u_model * vec4(in_position, 1.0));
}
