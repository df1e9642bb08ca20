// MSAA resolve of one multisampled target into one value per pixel (renderer/gl/msaa.py), in float.
// RESOLVE_BLACKMAN_HARRIS: the samples of the pixel and its 8 neighbours, weighted by the window at
// each sample's distance from the pixel centre (u_weights, from the GL's sample positions).
// RESOLVE_NEAREST: the front-most covered sample (least Z above 0 in .w), for the N/Z target.
uniform sampler2DMS u_samples;
layout(location = 0) out vec4 out_value;

#ifdef RESOLVE_BLACKMAN_HARRIS
uniform float u_weights[9 * SAMPLES];  // rows dy = -1..1, then dx = -1..1, then the sample

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 last = textureSize(u_samples) - 1;
    vec4 sum = vec4(0.0);
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 q = clamp(p + ivec2(dx, dy), ivec2(0), last);  // the image's edge repeats outwards
            int row = ((dy + 1) * 3 + dx + 1) * SAMPLES;
            for (int s = 0; s < SAMPLES; ++s) {
                sum += u_weights[row + s] * texelFetch(u_samples, q, s);
            }
        }
    }
    out_value = sum;
}
#endif

#ifdef RESOLVE_NEAREST
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 best = vec4(0.0);
    for (int s = 0; s < SAMPLES; ++s) {
        vec4 v = texelFetch(u_samples, p, s);
        if (v.w > 0.0 && (best.w <= 0.0 || v.w < best.w)) {
            best = v;
        }
    }
    out_value = best;
}
#endif
