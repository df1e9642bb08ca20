// Built-in shadow filter "pcss": a blocker search over the light's cone seen from the receiver,
// then a Poisson-disk PCF whose radius is the penumbra the blockers' depth gives.
// Written against the shadow-filter contract (docs/shaders.md).
float luces_shadow_filter(ShadowLookup s) {
    int t = s.tile;
    float receiver = linear_depth(t, s.depth);
    // Blocker search: the light's cone seen from the receiver, at the nearest possible blocker.
    vec4 proj = tiles[t].projection;
    float light_size = tiles[t].soft.x;
    vec4 rect = tiles[t].rect;
    float n = proj.x;
    float search = proj.z > 0.5
        ? 2.0 * (receiver - n) * light_size / proj.w
        : light_size * (receiver - n) / (max(receiver, 1e-6) * n * proj.w);
    search = clamp(search, 1.0, float(MAX_SOFT_TEXELS));
    float blockers = 0.0, count = 0.0;
    for (int i = 0; i < 16; ++i) {
        vec2 offset = POISSON[i] * search * u_atlas_texel;
        float d = texture(u_shadow_depth, clamp(s.uv + offset, rect.xy, rect.xy + rect.zw)).r;
        if (d < s.depth + dot(s.slope, offset)) { blockers += linear_depth(t, d); count += 1.0; }
    }
    if (count == 0.0) return 1.0;
    float blocker = blockers / count;
    float penumbra = proj.z > 0.5
        ? 2.0 * (receiver - blocker) * light_size / proj.w
        : 2.0 * light_size * (receiver - blocker) / max(blocker, 1e-6) / (proj.w * receiver);
    float radius = clamp(0.5 * penumbra, 1.0, float(MAX_SOFT_TEXELS));
    float sum = 0.0;
    for (int i = 0; i < 16; ++i) {
        vec2 offset = POISSON[i] * radius * u_atlas_texel;
        sum += compare_at(t, s.uv + offset, s.depth + dot(s.slope, offset));
    }
    return sum / 16.0;
}
