// Built-in shadow filter "pcss": a blocker search over the light's cone seen from the receiver,
// then a disk of compare taps whose radius is the penumbra the blockers' depth gives.
// Written against the shadow-filter contract (docs/shaders.md).
// Both use a Vogel disk (taps at radius sqrt((i + 0.5) / N), turned by the golden angle each)
// that each pixel turns by its own interleaved-gradient-noise angle. One pattern for every pixel,
// as the 16 Poisson taps were, draws each tap's edge as a copy of the shadow's outline across a
// wide penumbra (saw-tooth contours, tests/test_area_shadows.py); turned per pixel the taps
// cover the disk between neighbours, and the error is a fine grain instead.
// The taps' order and radii are the same either way; how they are looped is what a CPU
// rasterizer pays for. It runs a loop whose trip count is read at run time far slower than the
// same taps in straight-line code, even at one trip, but it skips a loop no pixel of a batch is
// in, where straight-line code runs for every pixel, masked. So where every built-in PCSS light
// has kernel 1 and looks its map up wherever it shines (SHADOW_PCSS_UNROLLED, the plan's: a cube's
// faces, a distant light's single map) the counts are constants and every loop has 16 trips,
// which the compiler unrolls; the 32 compare taps are two loops of 16 (a loop of 24 or more is not
// unrolled, and a loop around the two would be a loop again). A spot's taps, needed only in its
// cone, and a cascade's, needed twice only in its blend band, stay in do-while loops, as do wider
// kernels' luces:shadow:kernel k times the taps (a CPU rasterizer runs a for loop's body once
// more than its trip count; a do-while's exactly). docs/shadows.md, "Filters", has the costs.
// A supersampled pixel's samples share its taps (SHADOW_PCSS_SHARE, the plan's: 4): each turns its
// disks by its own angle, so each takes a quarter of them, 4 search and 8 compare taps, and a
// pixel of 2 x 2 samples gets as many as at 1x. So few are straight-line code in every light
// (SHADOW_PCSS_UNROLLED, spots' and cascades' too): cheaper than a loop's own cost.
#ifndef SHADOW_PCSS_SHARE
#define SHADOW_PCSS_SHARE 1
#endif
const int PCSS_SEARCH_TAPS = 16 / SHADOW_PCSS_SHARE;
const int PCSS_FILTER_TAPS = 32 / SHADOW_PCSS_SHARE;
const int PCSS_UNROLLED_TAPS = min(16, PCSS_FILTER_TAPS);  // the longest loop the compiler unrolls here
const mat2 GOLDEN_TURN = mat2(-0.73736887, 0.67549029, -0.67549029, -0.73736887);  // 2.39996 rad

// Search tap i of n: adds a blocker's linear depth to `blockers` and one to `count`.
void pcss_search_tap(ShadowLookup s, int i, int n, float search, vec4 rect, inout vec2 dir,
                     inout float blockers, inout float count) {
    vec2 offset = dir * (search * sqrt((float(i) + 0.5) / float(n))) * u_atlas_texel;
    float d = texture(u_shadow_depth, clamp(s.uv + offset, rect.xy, rect.xy + rect.zw)).r;
    if (d < s.depth + dot(s.slope, offset)) { blockers += linear_depth(s.tile, d); count += 1.0; }
    dir = GOLDEN_TURN * dir;
}

// Compare tap i of n over a disk of `radius` texels.
float pcss_filter_tap(ShadowLookup s, int i, int n, float radius, inout vec2 dir) {
    vec2 offset = dir * (radius * sqrt((float(i) + 0.5) / float(n))) * u_atlas_texel;
    dir = GOLDEN_TURN * dir;
    return compare_at(s.tile, s.uv + offset, s.depth + dot(s.slope, offset));
}

float luces_shadow_filter(ShadowLookup s) {
    int t = s.tile;
#ifdef SHADOW_PCSS_UNROLLED
    const int search_taps = PCSS_SEARCH_TAPS, filter_taps = PCSS_FILTER_TAPS;
#else
    int k = max(int(s.taps), 1);
    int search_taps = PCSS_SEARCH_TAPS * k, filter_taps = PCSS_FILTER_TAPS * k;
#endif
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
#ifdef SHADOW_PCSS_UNROLLED
    for (int i = 0; i < PCSS_SEARCH_TAPS; ++i) pcss_search_tap(s, i, search_taps, search, rect, dir, blockers, count);
#else
    int i = 0;
    do pcss_search_tap(s, i, search_taps, search, rect, dir, blockers, count); while (++i < search_taps);
#endif
    if (count == 0.0) return 1.0;
    float blocker = blockers / count;
    float penumbra = proj.z > 0.5
        ? 2.0 * (receiver - blocker) * light_size / proj.w
        : 2.0 * light_size * (receiver - blocker) / max(blocker, 1e-6) / (proj.w * receiver);
    float radius = clamp(0.5 * penumbra, 1.0, reach);
    float sum = 0.0;
    dir = start;
#ifdef SHADOW_PCSS_UNROLLED
    for (int i = 0; i < PCSS_UNROLLED_TAPS; ++i) sum += pcss_filter_tap(s, i, filter_taps, radius, dir);
    for (int i = PCSS_UNROLLED_TAPS; i < PCSS_FILTER_TAPS; ++i) sum += pcss_filter_tap(s, i, filter_taps, radius, dir);
#else
    i = 0;
    do sum += pcss_filter_tap(s, i, filter_taps, radius, dir); while (++i < filter_taps);
#endif
    return sum / float(filter_taps);
}
