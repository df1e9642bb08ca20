// Toon surface model: the diffuse term quantised into u_bands flat bands, plus a hard highlight.
// Binds with: uniform asset luces:shader:surface = @toon.glsl@ (docs/shaders.md).
uniform float u_bands;             // how many bands N.L is cut into (animatable)
uniform float u_highlight;         // N.H above which the highlight shows, e.g. 0.97
uniform vec3 u_highlight_color;    // the highlight's reflectance

vec3 luces_shade(Surface s, LightSample l) {
    float lambert = max(l.n_dot_l, 0.0);
    float band = ceil(lambert * u_bands) / u_bands;  // 0 stays 0; (0, 1/N] -> 1/N; ...
    vec3 h = normalize(l.to_light + s.to_eye);
    float highlight = (l.n_dot_l > 0.0 && dot(s.normal, h) > u_highlight) ? 1.0 : 0.0;
    return l.irradiance * (s.diffuse_color / PI * (band * l.diffuse) + u_highlight_color * (highlight * l.specular));
}
