// Spherical-harmonics irradiance of the dome: E(n) = sum_lm E_lm Y_lm(n), bands 0..SH_ORDER.
// The block holds E_lm already multiplied by Y_lm's normalisation (renderer/environment.py), so
// the shader only runs the associated-Legendre recurrence of renderer/sh.py:basis.
#include "generated/SHBlock.glsl"

vec3 sh_irradiance(vec3 n) {
    vec3 sum = vec3(0.0);
    vec2 power = vec2(1.0, 0.0);  // (x + iy)^m
    float start = 1.0;            // (2m - 1)!!
    for (int m = 0; m <= SH_ORDER; ++m) {
        float q_prev = 0.0, q = start;
        for (int l = m; l <= SH_ORDER; ++l) {
            if (l > m) {
                float q_next = (float(2 * l - 1) * n.z * q - float(l + m - 1) * q_prev) / float(l - m);
                q_prev = q;
                q = q_next;
            }
            int centre = l * l + l;
            if (m == 0) {
                sum += sh_coefficients[centre].rgb * q;
            } else {
                sum += sh_coefficients[centre + m].rgb * (q * power.x);
                sum += sh_coefficients[centre - m].rgb * (q * power.y);
            }
        }
        power = vec2(power.x * n.x - power.y * n.y, power.x * n.y + power.y * n.x);
        start *= float(2 * m + 1);
    }
    return max(sum, vec3(0.0));  // a truncated series can dip below zero opposite bright sources
}
