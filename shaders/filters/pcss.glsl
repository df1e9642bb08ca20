// Built-in shadow filter "pcss": a blocker search over the light's cone seen from the receiver,
// then a disk of compare taps whose radius is the penumbra the blockers' depth gives.
// Written against the shadow-filter contract (docs/shaders.md).
// Both use a Vogel disk (taps at radius sqrt((i + 0.5) / N), turned by the golden angle each)
// that each pixel turns by its own interleaved-gradient-noise angle. One pattern for every pixel,
// as the 16 Poisson taps were, draws each tap's edge as a copy of the shadow's outline across a
// wide penumbra (saw-tooth contours, tests/test_area_shadows.py); turned per pixel the taps
// cover the disk between neighbours, and the error is a fine grain instead.
// do-while loops: a CPU rasterizer runs a for loop's body once more than its trip count. Their
// trip counts are luces:shadow:kernel times these, read from the tile: a count the compiler knows
// unrolls the loop, and a CPU rasterizer runs unrolled code in full for every pixel it shades
// together, where a loop stops once no pixel is left in it (no blocker, out of the light).
const int PCSS_SEARCH_TAPS = 16;
const int PCSS_FILTER_TAPS = 32;
const mat2 GOLDEN_TURN = mat2(-0.73736887, 0.67549029, -0.67549029, -0.73736887);  // 2.39996 rad

float luces_shadow_filter(ShadowLookup s) {
    int t = s.tile;
    int k = max(int(s.taps), 1);
    int search_taps = PCSS_SEARCH_TAPS * k, filter_taps = PCSS_FILTER_TAPS * k;
    float receiver = linear_depth(t, s.depth);
    // Blocker search: the light's cone seen from the receiver, at the nearest possible blocker.
    vec4 proj = tiles[t].projection;
    float light_size = tiles[t].soft.x;
    vec4 rect = tiles[t].rect;
    float n = proj.x;
    float search = proj.z > 0.5
        ? 2.0 * (receiver - n) * light_size / proj.w
        : light_size * (receiver - n) / (max(receiver, 1e-6) * n * proj.w);
    float reach = min(float(MAX_SOFT_TEXELS), tiles[t].contact.y);  // within a cube face's margin
    search = clamp(search, 1.0, reach);
    float turn = 6.28318531 * fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
    vec2 start = vec2(cos(turn), sin(turn));
    vec2 dir = start;
    float blockers = 0.0, count = 0.0;
    int i = 0;
    do {
        vec2 offset = dir * (search * sqrt((float(i) + 0.5) / float(search_taps))) * u_atlas_texel;
        float d = texture(u_shadow_depth, clamp(s.uv + offset, rect.xy, rect.xy + rect.zw)).r;
        if (d < s.depth + dot(s.slope, offset)) { blockers += linear_depth(t, d); count += 1.0; }
        dir = GOLDEN_TURN * dir;
    } while (++i < search_taps);
    if (count == 0.0) return 1.0;
    float blocker = blockers / count;
    float penumbra = proj.z > 0.5
        ? 2.0 * (receiver - blocker) * light_size / proj.w
        : 2.0 * light_size * (receiver - blocker) / max(blocker, 1e-6) / (proj.w * receiver);
    float radius = clamp(0.5 * penumbra, 1.0, reach);
    float sum = 0.0;
    dir = start;
    i = 0;
    do {
        vec2 offset = dir * (radius * sqrt((float(i) + 0.5) / float(filter_taps))) * u_atlas_texel;
        sum += compare_at(t, s.uv + offset, s.depth + dot(s.slope, offset));
        dir = GOLDEN_TURN * dir;
    } while (++i < filter_taps);
    return sum / float(filter_taps);
}
