// Gobo light model: the light's own falloff and cone (incident()), multiplied by an image
// projected from the light like a slide. u_gobo_projection maps world points to the slide's clip
// space; outside the slide no light passes.
uniform sampler2D u_gobo;          // the slide (an image file, read by OpenImageIO)
uniform mat4 u_gobo_projection;    // world -> the slide's clip space (column-vector convention)

vec3 luces_light(int light, vec3 position, out vec3 to_light) {
    vec3 irradiance = incident(light, position, to_light);
    vec4 clip = u_gobo_projection * vec4(position, 1.0);
    vec2 uv = clip.xy / max(clip.w, 1e-6) * 0.5 + 0.5;
    // Sampled before any branch: mipmapping needs the neighbouring pixels' uv (GLSL's implicit
    // derivatives are undefined in non-uniform control flow).
    vec3 slide = texture(u_gobo, uv).rgb;
    bool inside = clip.w > 0.0 && all(greaterThanEqual(uv, vec2(0.0))) && all(lessThanEqual(uv, vec2(1.0)));
    return inside ? irradiance * slide : vec3(0.0);
}
