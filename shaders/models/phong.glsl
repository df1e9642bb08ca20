// Built-in surface model: Lambert diffuse plus the original design's Phong lobe, I k_s (R.V)^n
// (docs/radiometry.md). Written against the surface-model contract (docs/shaders.md).
#define LUCES_PHONG_LOBE
#include "brdf.glsl"

vec3 luces_shade(Surface s, LightSample l) {
    float facing = l.n_dot_l > 0.0 ? 1.0 : 0.0;
    float lobe = phong_lobe(l.n_dot_l, s.n_dot_v, dot(l.to_light, s.to_eye), s.exponent);
    return s.diffuse_color * (l.diffuse / PI) * l.cosine_irradiance
           + l.irradiance * s.specular_color
             * (facing * l.specular * lobe * l.lobe_scale);
}
