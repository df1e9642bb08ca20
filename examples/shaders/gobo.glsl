// Gobo light model: the light's own falloff and cone (incident()), multiplied by an image
// projected from the light like a slide. u_gobo_projection maps world points to the slide's clip
// space; outside the slide no light passes.
uniform sampler2D u_gobo;          // the slide (an image file, read by OpenImageIO)
uniform mat4 u_gobo_projection;    // world -> the slide's clip space (column-vector convention)

vec3 luces_light(int light, vec3 position, out vec3 to_light) {
    vec3 irradiance = incident(light, position, to_light);
    vec4 clip = u_gobo_projection * vec4(position, 1.0);
    if (clip.w <= 0.0) return vec3(0.0);
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return vec3(0.0);
    return irradiance * texture(u_gobo, uv).rgb;
}
