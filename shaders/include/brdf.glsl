// Phong and Blinn-Phong lobes of docs/radiometry.md, for surface models (shaders/models/).
// Written in the three cosines a model has anyway, N.L, N.V and L.V: R.V = 2 (N.L)(N.V) - L.V and
// N.H = (N.L + N.V) / |L + V| with |L + V|^2 = 2 + 2 L.V, so no vector is built or normalised per light.
#ifndef LUCES_BRDF
#define LUCES_BRDF
// pow(0, 0) is undefined in GLSL: exponent 0 means a constant lobe.
float lobe_power(float c, float exponent) { return exponent > 0.0 ? pow(c, exponent) : 1.0; }

float phong_lobe(float n_dot_l, float n_dot_v, float l_dot_v, float exponent) {
    return lobe_power(max(2.0 * n_dot_l * n_dot_v - l_dot_v, 0.0), exponent);
}

float blinn_phong_lobe(float n_dot_l, float n_dot_v, float l_dot_v, float exponent) {
    // L = -V leaves H undefined: the floor keeps it finite (N.L <= 0 there, and the lobe is unused).
    return lobe_power(max((n_dot_l + n_dot_v) * inversesqrt(max(2.0 + 2.0 * l_dot_v, 1e-12)), 0.0), exponent);
}

// Karis-style energy normalisation of a lobe evaluated at an area light's representative point,
// for a light of solid angle omega: a lobe of integral W over the sphere and a light of solid angle
// omega convolve, as two Gaussians of those integrals, to a peak W / (W + omega) of the light's
// L * omega. W = 2 pi / n for Phong's (R.V)^n and 8 pi / n for Blinn-Phong's (N.H)^n (whose half
// vector moves at half the light's angle): 1 for a point light, W / omega once the light holds the lobe.
float phong_area_scale(float exponent, float omega) { return 1.0 / (1.0 + exponent * omega / (2.0 * PI)); }
float blinn_phong_area_scale(float exponent, float omega) { return 1.0 / (1.0 + exponent * omega / (8.0 * PI)); }
#endif
