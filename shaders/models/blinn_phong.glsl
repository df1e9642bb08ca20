// Built-in surface model: Lambert diffuse plus the Blinn-Phong lobe of docs/radiometry.md.
// Written against the surface-model contract (shaders/include/contract.glsl, docs/shaders.md).
#include "brdf.glsl"

vec3 luces_shade(Surface s, LightSample l) {
    // No early exit for back-facing lights: a CPU rasterizer would run the rest anyway.
    float facing = l.n_dot_l > 0.0 ? 1.0 : 0.0;
    float lobe = blinn_phong_lobe(l.n_dot_l, s.n_dot_v, dot(l.to_light, s.to_eye), s.exponent);
    return s.diffuse_color * (l.diffuse / PI) * l.cosine_irradiance
           + l.irradiance * s.specular_color
             * (facing * l.specular * lobe * l.lobe_scale);
}
