// Built-in shadow filter "hard": the one texel the receiver falls in, no blending.
// Written against the shadow-filter contract (docs/shaders.md).
float luces_shadow_filter(ShadowLookup s) {
    vec2 centre = (floor(s.uv / u_atlas_texel) + 0.5) * u_atlas_texel;
    return compare_at(s.tile, centre, s.depth);
}
