// A Poisson-disk shadow filter of a fixed world-independent radius: 16 hardware-compared taps
// spread over u_radius texels, a softer, grain-free alternative to wide PCF.
uniform float u_radius;  // the disk's radius in shadow-map texels

float luces_shadow_filter(ShadowLookup s) {
    float sum = 0.0;
    for (int i = 0; i < 16; ++i) {
        vec2 offset = POISSON[i] * u_radius * u_atlas_texel;
        sum += compare_at(s.tile, s.uv + offset, s.depth + dot(s.slope, offset));
    }
    return sum / 16.0;
}
