// Built-in shadow filter "pcf": k x k hardware-compared (bilinear) taps one texel apart, centred
// on the receiver: k = 1 is one bilinear tap, k = 2 covers 3x3 texels with tent weights, k = 3 4x4.
// Written against the shadow-filter contract (docs/shaders.md).
// When every PCF light has kernel 1 (SHADOW_PCF_KERNEL, the plan's widest) there is no loop: on a
// CPU rasterizer the loop's bookkeeping costs as much as the tap. Otherwise do-while loops: a CPU
// rasterizer runs a for loop's body once more than its trip count (every lane masked off), a
// do-while's exactly.
float luces_shadow_filter(ShadowLookup s) {
#if SHADOW_PCF_KERNEL == 1
    return compare_at(s.tile, s.uv, s.depth);
#else
    int k = max(int(s.taps), 1);
    float centre = 0.5 * float(k - 1);
    float sum = 0.0;
    int y = 0;
    do {
        int x = 0;
        do {
            vec2 offset = (vec2(x, y) - centre) * u_atlas_texel;
            sum += compare_at(s.tile, s.uv + offset, s.depth + dot(s.slope, offset));
        } while (++x < k);
    } while (++y < k);
    return sum / float(k * k);
#endif
}
