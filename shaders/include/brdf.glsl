// Phong and Blinn-Phong lobes of docs/radiometry.md; SPECULAR_PHONG picks the original design's form.
// Written in the three cosines the caller has anyway, N.L, N.V and L.V: R.V = 2 (N.L)(N.V) - L.V and
// N.H = (N.L + N.V) / |L + V| with |L + V|^2 = 2 + 2 L.V, so no vector is built or normalised per light.
float specular_lobe(float n_dot_l, float n_dot_v, float l_dot_v, float exponent) {
#ifdef SPECULAR_PHONG
    float c = max(2.0 * n_dot_l * n_dot_v - l_dot_v, 0.0);
#else
    // L = -V leaves H undefined: the floor keeps it finite (N.L <= 0 there, and the lobe is unused).
    float c = max((n_dot_l + n_dot_v) * inversesqrt(max(2.0 + 2.0 * l_dot_v, 1e-12)), 0.0);
#endif
    // pow(0, 0) is undefined in GLSL: exponent 0 means a constant lobe.
    return exponent > 0.0 ? pow(c, exponent) : 1.0;
}
