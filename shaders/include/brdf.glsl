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

// The lobe as an angular Gaussian about the mirror ray, for area lights (area_lights.glsl): its widths
// (rad) in the plane of incidence and across it. (N.H)^n ~ exp(-n theta_h^2 / 2), and the light
// direction turns twice the half vector in the plane and 2 N.V times it across; (R.V)^n turns
// with R. A model file that #defines LUCES_PHONG_LOBE before this include gets Phong's.
vec2 lobe_sigmas(float exponent, float n_dot_v) {
    float sigma = inversesqrt(exponent + 1.0);  // 2 pi sigma^2 = 2 pi / (n + 1), the exact integral of cos^n
#ifdef LUCES_PHONG_LOBE
    return vec2(sigma);
#else
    return 2.0 * sigma * vec2(1.0, max(n_dot_v, 1e-2));
#endif
}

// The model's lobe, by the same switch.
float lobe_at(float n_dot_l, float n_dot_v, float l_dot_v, float exponent) {
#ifdef LUCES_PHONG_LOBE
    return phong_lobe(n_dot_l, n_dot_v, l_dot_v, exponent);
#else
    return blinn_phong_lobe(n_dot_l, n_dot_v, l_dot_v, exponent);
#endif
}
#endif
