// MSAA resolve (renderer/gl/msaa.py), in float. Each coverage sample takes the shade of the 1x
// pixel, in its own pixel's 3x3 neighbourhood, whose surface it matches best (depth and normal of
// the shaded pixels' geometry target against the sample's key); the samples are then weighted:
// RADIUS 0, the box (the pixel's own samples, alike); RADIUS 1, Blackman-Harris over the samples of
// the pixel and its 8 neighbours (u_weights, from the samples' positions).
// The geometry target (N, Z) is never averaged: it is the shade of the front-most own sample.
//
// Four stages, so that the search runs only near edges (a CPU rasterizer runs both sides of a
// branch, but skips a block whose every pixel fails the depth test):
// STAGE_CLASSIFY: 1 where every sample of the pixel sees the surface at its centre, else 0 (with
// RADIUS 0 as the mark itself: depth 0.75 or 0.25);
// STAGE_MARK (RADIUS 1): depth 0.75 where the whole 3x3 neighbourhood is 1, else 0.25;
// STAGE_INTERIOR (drawn at depth 0.5, passing where 0.75): the fixed filter of the shaded pixels
// (RADIUS 0 has none: the shaded targets are copied whole first);
// STAGE_EDGE (passing where 0.25): each sample's search, as above.
#include "common.glsl"
uniform sampler2D u_shaded[TARGETS];       // the main pass's targets, shaded once per pixel
uniform sampler2DMS u_coverage[PASSES];    // each coverage pass's keys, SAMPLES a pixel
uniform vec2 u_positions[PASSES * SAMPLES];  // each sample's offset from its pixel's centre, in pixels
uniform float u_weights[(2 * RADIUS + 1) * (2 * RADIUS + 1) * PASSES * SAMPLES];
#if defined(STAGE_INTERIOR) || defined(STAGE_EDGE)
layout(location = 0) out vec4 out_values[TARGETS];
#endif
#if defined(STAGE_CLASSIFY) && RADIUS > 0
layout(location = 0) out float out_flag;
#endif
#ifdef STAGE_MARK
uniform sampler2D u_flags;
#endif
#ifdef STAGE_INTERIOR
uniform float u_pixel_weights[(2 * RADIUS + 1) * (2 * RADIUS + 1)];  // each neighbour's samples' weights summed
#endif

const float BACKGROUND_MISMATCH = 1e6;  // a sample that sees a surface never takes the background's shade
const float NORMAL_WEIGHT = 0.25;       // a turn of 90 degrees weighs as a 25% depth difference
const float DISTANCE_WEIGHT = 1e-4;     // among equal matches, the pixel centre nearest the sample
const float SAME_SURFACE = 2e-3;        // a sample this close to its pixel's centre takes its shade unsearched
                                        // (above the key's rounding: 1.2e-4 of depth, 4 degrees of normal)

ivec2 last_pixel;

vec4 shaded(int target, ivec2 pixel) {
    return texelFetch(u_shaded[target], clamp(pixel, ivec2(0), last_pixel), 0);
}

float mismatch(float key, vec4 geometry) {
    bool sees = key > 0.0, shows = geometry.w > 0.0;
    if (sees != shows) return BACKGROUND_MISMATCH;
    if (!sees) return 0.0;
    float depth = key_depth(key);
    return abs(depth - geometry.w) / depth + NORMAL_WEIGHT * (1.0 - dot(key_normal(key), geometry.xyz));
}

// The 1x pixel whose shade the sample of `pixel` at `offset` with `key` takes.
ivec2 source_of(ivec2 pixel, float key, vec2 offset) {
    ivec2 best = pixel;
    float best_cost = 2.0 * BACKGROUND_MISMATCH;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 q = pixel + ivec2(dx, dy);
            vec2 to_centre = vec2(dx, dy) - offset;
            float cost = mismatch(key, shaded(GEOMETRY_TARGET, q)) + DISTANCE_WEIGHT * dot(to_centre, to_centre);
            if (cost < best_cost) {
                best_cost = cost;
                best = q;
            }
        }
    }
    return best;
}

float key_of(ivec2 pixel, int pass, int s) {
    return texelFetch(u_coverage[pass], clamp(pixel, ivec2(0), last_pixel), s).r;
}


#ifdef STAGE_CLASSIFY
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    last_pixel = textureSize(u_shaded[0], 0) - 1;
    vec4 own = shaded(GEOMETRY_TARGET, p);
    bool same = true;
    for (int pass = 0; pass < PASSES; ++pass) {
        for (int s = 0; s < SAMPLES; ++s) same = same && mismatch(key_of(p, pass, s), own) < SAME_SURFACE;
    }
#if RADIUS > 0
    out_flag = same ? 1.0 : 0.0;
#else
    gl_FragDepth = same ? 0.75 : 0.25;
#endif
}
#endif

#ifdef STAGE_MARK
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 last = textureSize(u_flags, 0) - 1;
    float all_same = 1.0;
    for (int dy = -RADIUS; dy <= RADIUS; ++dy) {
        for (int dx = -RADIUS; dx <= RADIUS; ++dx) {
            all_same = min(all_same, texelFetch(u_flags, clamp(p + ivec2(dx, dy), ivec2(0), last), 0).r);
        }
    }
    gl_FragDepth = all_same > 0.5 ? 0.75 : 0.25;
}
#endif

#ifdef STAGE_INTERIOR
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    last_pixel = textureSize(u_shaded[0], 0) - 1;
    for (int t = 0; t < TARGETS; ++t) out_values[t] = vec4(0.0);
    int w = 0;
    for (int dy = -RADIUS; dy <= RADIUS; ++dy) {
        for (int dx = -RADIUS; dx <= RADIUS; ++dx, ++w) {
            for (int t = 0; t < TARGETS; ++t) out_values[t] += u_pixel_weights[w] * shaded(t, p + ivec2(dx, dy));
        }
    }
    out_values[GEOMETRY_TARGET] = shaded(GEOMETRY_TARGET, p);
}
#endif

#ifdef STAGE_EDGE
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    last_pixel = textureSize(u_shaded[0], 0) - 1;
    vec4 sums[TARGETS];
    for (int t = 0; t < TARGETS; ++t) sums[t] = vec4(0.0);
    int w = 0;
    for (int dy = -RADIUS; dy <= RADIUS; ++dy) {
        for (int dx = -RADIUS; dx <= RADIUS; ++dx) {
            ivec2 q = p + ivec2(dx, dy);
            vec4 own = shaded(GEOMETRY_TARGET, q);
            float own_weight = 0.0;  // of the samples of q that see the surface at q's centre
            for (int pass = 0; pass < PASSES; ++pass) {
                for (int s = 0; s < SAMPLES; ++s, ++w) {
                    float key = key_of(q, pass, s);
                    if (mismatch(key, own) < SAME_SURFACE) {
                        own_weight += u_weights[w];
                        continue;
                    }
                    ivec2 source = source_of(q, key, u_positions[pass * SAMPLES + s]);
                    for (int t = 0; t < TARGETS; ++t) sums[t] += u_weights[w] * shaded(t, source);
                }
            }
            if (own_weight > 0.0) {
                for (int t = 0; t < TARGETS; ++t) sums[t] += own_weight * shaded(t, q);
            }
        }
    }
    for (int t = 0; t < TARGETS; ++t) out_values[t] = sums[t];
    // N and Z: the front-most of the pixel's own samples that sees a surface, or the background (0)
    float front = 0.0;
    int front_sample = -1;
    for (int i = 0; i < PASSES * SAMPLES; ++i) {
        float key = key_of(p, i / SAMPLES, i % SAMPLES);
        if (key > 0.0 && (front_sample < 0 || key_depth(key) < key_depth(front))) {
            front = key;
            front_sample = i;
        }
    }
    out_values[GEOMETRY_TARGET] = front_sample < 0 ? vec4(0.0)
        : shaded(GEOMETRY_TARGET, source_of(p, front, u_positions[front_sample]));
}
#endif
