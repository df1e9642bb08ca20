// Shadow lookups into the shadow atlas: one depth texture holding every light's tiles
// (one tile per distant or spot light, six per point/rect/disk light). Packed by renderer/gl/shadows.py.
const int FILTER_HARD = 0;
const int FILTER_PCF = 1;
const int FILTER_PCSS = 2;
#ifndef SHADOW_PCF_KERNEL
#define SHADOW_PCF_KERNEL 0  // the widest PCF kernel (renderer/plan/variant.py); 0: no light uses PCF
#endif
const float PCF_TAP_DIAGONAL = 1.41421356;  // texels from a hardware PCF tap's point to its farthest texel centre
const float ALONG_LIGHT = 1.0;  // normal offsets of a lookup's depth margin taken along the light's ray, at most

// The ShadowBlock of ShadowTile records, declared in renderer/blocks.py:
#include "generated/ShadowBlock.glsl"

uniform sampler2DShadow u_shadow_compare;  // the atlas with hardware depth compare (PCF)
uniform sampler2D u_shadow_depth;          // the same atlas, raw depths (PCSS blocker search)
uniform vec2 u_atlas_texel;                // 1 / atlas size

const vec2 POISSON[16] = vec2[](
    vec2(-0.94201624, -0.39906216), vec2(0.94558609, -0.76890725), vec2(-0.09418410, -0.92938870),
    vec2(0.34495938, 0.29387760), vec2(-0.91588581, 0.45771432), vec2(-0.81544232, -0.87912464),
    vec2(-0.38277543, 0.27676845), vec2(0.97484398, 0.75648379), vec2(0.44323325, -0.97511554),
    vec2(0.53742981, -0.47373420), vec2(-0.26496911, -0.41893023), vec2(0.79197514, 0.19090188),
    vec2(-0.24188840, 0.99706507), vec2(-0.81409955, 0.91437590), vec2(0.19984126, 0.78641367),
    vec2(0.14383161, -0.14100617));

// Which of a point light's six tiles holds direction d (+X, -X, +Y, -Y, +Z, -Z).
int cube_face(vec3 d) {
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x > 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y > 0.0 ? 2 : 3;
    return d.z > 0.0 ? 4 : 5;
}

float linear_depth(int t, float depth01) {
    float n = tiles[t].projection.x, f = tiles[t].projection.y;
    if (tiles[t].projection.z > 0.5) return n + depth01 * (f - n);
    float z = depth01 * 2.0 - 1.0;
    return 2.0 * n * f / (f + n - z * (f - n));
}

// Atlas uv and depth of world point x in tile t.
vec3 project_to_tile(int t, vec3 x) {
    vec4 clip = tiles[t].view_projection * vec4(x, 1.0);
    vec3 ndc = clip.xyz * (1.0 / clip.w);  // one division, not three
    vec4 rect = tiles[t].rect;
    return vec3(rect.xy + (ndc.xy * 0.5 + 0.5) * rect.zw, ndc.z * 0.5 + 0.5);
}

// Receiver-plane depth bias (Isidoro 2006): how the receiver's depth changes per unit of atlas uv
// on the plane through q with normal n, so that wide kernels compare each tap against the
// receiver's own depth there instead of the centre's (no acne from PCSS or wide PCF on slopes).
vec2 receiver_slope(int t, vec3 q, vec3 n, vec3 centre, float h) {
#ifdef SHADOW_RECEIVER_PLANE
    vec3 t1 = normalize(cross(n, abs(n.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 t2 = cross(n, t1);
    vec3 a = project_to_tile(t, q + t1 * h) - centre;
    vec3 b = project_to_tile(t, q + t2 * h) - centre;
    mat2 m = mat2(a.xy, b.xy);
    float det = determinant(m);
    if (abs(det) < 1e-24) return vec2(0.0);
    return transpose(inverse(m)) * vec2(a.z, b.z);
#else
    return vec2(0.0);
#endif
}

float compare_at(int t, vec2 uv, float depth) {
    // Stay half a texel inside the tile so bilinear compare never reads a neighbour.
    vec4 rect = tiles[t].rect;
    vec2 lo = rect.xy + 0.5 * u_atlas_texel, hi = rect.xy + rect.zw - 0.5 * u_atlas_texel;
    return texture(u_shadow_compare, vec3(clamp(uv, lo, hi), depth));
}

// The shadow-filter contract (docs/shaders.md): a filter defines
//     float luces_shadow_filter(ShadowLookup s)
// and returns the receiver's visibility in [0, 1]. It may read the tile (tiles[s.tile]), the atlas
// (compare_at, u_shadow_compare, u_shadow_depth, u_atlas_texel), linear_depth and POISSON.
struct ShadowLookup {
    int tile;      // the shadow tile the receiver falls in: tiles[tile]
    vec2 uv;       // the receiver's atlas uv
    float depth;   // the receiver's depth in the tile, [0, 1], depth bias applied
    vec2 slope;    // receiver-plane depth change per unit of atlas uv (0 unless wide kernels or user filters need it)
    float taps;    // the light's luces:shadow:kernel (PCF: fewer in coarser cascades; PCSS: a multiplier of its taps)
};

// The built-in filters, each compiled only when some light uses it (SHADOW_FILTER_* from the
// plan): a CPU rasterizer runs both sides of a branch, so an unused PCSS path would cost every pixel.
#ifdef SHADOW_FILTER_HARD
#define luces_shadow_filter luces_filter_hard
#include "filters/hard.glsl"
#undef luces_shadow_filter
#endif
#ifdef SHADOW_FILTER_PCF
#define luces_shadow_filter luces_filter_pcf
#include "filters/pcf.glsl"
#undef luces_shadow_filter
#endif
#ifdef SHADOW_FILTER_PCSS
#define luces_shadow_filter luces_filter_pcss
#include "filters/pcss.glsl"
#undef luces_shadow_filter
#endif
#ifdef USER_SHADOW_FILTERS
const int FILTER_USER = 3;  // user filter k has filter code FILTER_USER + k
#include "luces/user_shadow_filters.glsl"
#endif

// The filter light slot `light` is drawn with: the plan's, a constant, in the slots whose index
// the compiler knows (SHADOW_SLOT_FILTERS, renderer/plan/variant.py), else its tile's. A CPU
// rasterizer runs both sides of every branch, masked: with the filter a run-time value, each light
// ran the code of every filter compiled in (one PCSS light cost the whole frame 1.6x); with a
// constant the other filters' branches fold away. The light block puts a light whose filter is not
// its slot's in a later slot (renderer/gl/light_block.py), so the constant is always true.
int slot_filter(int light, int t) {
#ifdef SHADOW_SLOT_FILTERS
    const int planned[] = int[](SHADOW_SLOT_FILTERS);
    if (light < planned.length()) return planned[light];
#endif
    return int(tiles[t].filter_params.x);
}

// Fraction of light number `light` reaching point p with normal n through shadow tile t.
float tile_visibility(int light, int t, vec3 p, vec3 n, float n_dot_l) {
    vec3 light_position = lights[light].position.xyz;  // used by point-like lights only
    vec4 shadow_info = lights[light].shadow_info;
    vec4 proj = tiles[t].projection;
    vec4 filter_params = tiles[t].filter_params;
    // Normal offset: move the lookup along the normal by a few texels' world size at p, scaled by
    // sin(angle to the light): where the light is head-on there is no acne to avoid, and a full
    // offset would lift lookups into the casters resting on the surface (contact shadows creep).
    float texel = proj.w;
    if (proj.z < 0.5) texel *= length(p - light_position);
    float sin_l = sqrt(max(1.0 - n_dot_l * n_dot_l, 0.0));
    // Where the casters' slope offset is clamped (to soft.z texels; 0: not clamped) it no longer
    // covers a steep plane's own depth across a PCF tap's 2 x 2 texels, sqrt(2) tan(angle) texels
    // of it: the normal offset, a margin of normalOffset tan(angle), grows to give the rest.
    // That is normalOffset * max(1, sqrt(2) - clamped / tan) texels times sin, with no division.
    float clamped = tiles[t].soft.z;
    float lift = clamped > 0.0 ? max(sin_l, PCF_TAP_DIAGONAL * sin_l - clamped * n_dot_l) : sin_l;
    // That lift along n is a depth margin of lift / cos along the light's ray. Moved along n, the
    // lookup also moves sideways, and so does every shadow edge on the receiver: towards the light,
    // by lift tan(angle) texels, half a texel where the light is 40 degrees off the normal. So up to
    // ALONG_LIGHT offsets of the margin are taken along the ray instead, which moves no edge; only
    // where grazing light asks for more (where the lift along n is bounded and the margin is not)
    // does the rest go along n. The margin, and so the acne it keeps away, is the same.
    float offset = filter_params.w * texel;
    float along = min(offset * lift / max(n_dot_l, 1e-4), ALONG_LIGHT * offset);
    vec3 to_light = normalize(lights[light].position.xyz - p * lights[light].position.w);
    vec3 q = p + to_light * along + n * max(offset * lift - along * n_dot_l, 0.0);
    vec4 clip = tiles[t].view_projection * vec4(q, 1.0);
    vec3 ndc = clip.xyz * (1.0 / clip.w);  // one division, not three
    if (clip.w <= 0.0 || any(greaterThan(abs(ndc), vec3(1.0)))) return 1.0;  // outside: nothing casts here
    vec4 rect = tiles[t].rect;
    vec2 uv = rect.xy + (ndc.xy * 0.5 + 0.5) * rect.zw;
    float depth = ndc.z * 0.5 + 0.5 - filter_params.z;
    int kind = slot_filter(light, t);
    // The receiver's slope only for the filters that reach past their own texels: PCSS, user
    // filters (codes past PCSS's), and PCF where some light's kernel is wider than 2 (a cascade's
    // kernel narrows with its texels, so not per tile); not for every light as soon as one needs it.
    bool wide = kind >= FILTER_PCSS || (kind == FILTER_PCF && SHADOW_PCF_KERNEL > 2);
    vec2 slope = wide ? receiver_slope(t, q, n, vec3(uv, ndc.z * 0.5 + 0.5), texel) : vec2(0.0);
    ShadowLookup lookup = ShadowLookup(t, uv, depth, slope, filter_params.y);
    float visibility = 1.0;
#ifdef SHADOW_FILTER_HARD
    if (kind == FILTER_HARD) visibility = luces_filter_hard(lookup);
#endif
#ifdef SHADOW_FILTER_PCF
    if (kind == FILTER_PCF) visibility = luces_filter_pcf(lookup);
#endif
#ifdef SHADOW_FILTER_PCSS
    if (kind == FILTER_PCSS) visibility = luces_filter_pcss(lookup);
#endif
#ifdef USER_SHADOW_FILTERS
    if (kind >= FILTER_USER) visibility = user_shadow_filter(kind - FILTER_USER, lookup);
#endif
#ifdef SHADOW_DISTANCE
    // ShadowAPI shadow:distance / falloff / falloffGamma: occluders far from the receiver fade out.
    float max_distance = shadow_info.z;
    if (max_distance > 0.0 && visibility < 1.0) {
        float occluder = linear_depth(t, texture(u_shadow_depth, uv).r);
        float gap = linear_depth(t, depth) - occluder;
        float falloff = clamp(shadow_info.w, 0.0, max_distance);  // the fade lies within the distance
        float strength = gap >= max_distance ? 0.0
            : (falloff > 0.0 ? pow(clamp((max_distance - gap) / falloff, 0.0, 1.0), lights[light].shadow_color.a)
                             : 1.0);
        visibility = 1.0 - (1.0 - visibility) * strength;
    }
#endif
    return visibility;
}

#ifdef SHADOW_CASCADES
uniform vec4 u_view_plane;  // the camera's view depth of p is dot(u_view_plane, vec4(p, 1))
const float CASCADE_BLEND = 0.1;  // renderer/shadows/frusta.py: the band before a split that blends
#endif

#ifdef SHADOW_CONTACT
uniform sampler2D u_contact_depth;        // the casters' window depth from the camera (renderer/gl/contact.py)
uniform mat4 u_contact_view_projection;   // world -> clip of that pass
uniform vec4 u_contact_depth_params;      // its projection's m22, m23, m32, m33
const int CONTACT_STEPS = 12;
// How thick the march takes a caster to be, as a share of its length: a step farther behind the
// depth buffer than that passes beside or behind the caster, not through it. As thick as the whole
// march, a receiver just beside an object (a table under a spot, seen past a ball's silhouette)
// darkened wherever its march crossed the object's outline (docs/cascades.md, tests/test_contact.py).
const float CONTACT_THICKNESS = 0.25;

float contact_view_depth(float ndc_z) {
    vec4 m = u_contact_depth_params;
    return -(m.y - ndc_z * m.w) / (ndc_z * m.z - m.x);
}

// Contact shadow: 0 where a march of `len` metres from p towards the light passes behind a caster
// in the camera's depth (by less than CONTACT_THICKNESS * `len`), else 1.
// Each step's tolerance is the depth buffer's own change over one texel there (plus 0.2 % of the
// depth): a surface seen at a grazing angle spans a wide depth within a texel, and the march's
// first steps, still over the receiver's own texel, would otherwise find it in front of them.
float contact_visibility(vec3 p, vec3 to_light, float len) {
    vec2 texel = 1.0 / vec2(textureSize(u_contact_depth, 0));
    for (int i = 1; i <= CONTACT_STEPS; ++i) {
        vec4 clip = u_contact_view_projection * vec4(p + to_light * (len * float(i) / float(CONTACT_STEPS)), 1.0);
        if (clip.w <= 0.0) break;
        vec3 ndc = clip.xyz / clip.w;
        if (any(greaterThan(abs(ndc), vec3(1.0)))) break;  // off screen: nothing known there
        vec2 uv = ndc.xy * 0.5 + 0.5;
        float sample_depth = contact_view_depth(ndc.z);
        float scene_depth = contact_view_depth(texture(u_contact_depth, uv).r * 2.0 - 1.0);
        float across = contact_view_depth(texture(u_contact_depth, uv + vec2(texel.x, 0.0)).r * 2.0 - 1.0);
        float up = contact_view_depth(texture(u_contact_depth, uv + vec2(0.0, texel.y)).r * 2.0 - 1.0);
        float tolerance = max(abs(across - scene_depth), abs(up - scene_depth)) + 0.002 * sample_depth;
        float gap = sample_depth - scene_depth;
        if (gap > tolerance && gap < CONTACT_THICKNESS * len) return 0.0;
    }
    return 1.0;
}
#endif

// Fraction of light number `light` reaching point p with normal n (1 lit, 0 shadowed).
float shadow_visibility(int light, vec3 p, vec3 n, float n_dot_l) {
    int t = int(lights[light].cone.w);
#ifdef SHADOW_CONTACT
    float contact = tiles[t].contact.x;
    if (contact > 0.0) {
        vec3 to_light = normalize(lights[light].position.xyz - p * lights[light].position.w);
        if (contact_visibility(p, to_light, contact) == 0.0) return 0.0;
    }
#endif
    if (lights[light].shadow_info.x > 0.5) t += cube_face(p - lights[light].position.xyz);
#ifdef SHADOW_CASCADES
    // A distant light's cascades (soft.w: the view depth each ends at; 0: no cascades): the first
    // whose split lies beyond p, and across the last CASCADE_BLEND before its split, the next.
    if (tiles[t].soft.w > 0.0) {
        float d = dot(u_view_plane, vec4(p, 1.0));
        while (d > tiles[t].soft.w) ++t;
        float split = tiles[t].soft.w;
        float w = clamp((d - split * (1.0 - CASCADE_BLEND)) / (split * CASCADE_BLEND), 0.0, 1.0);
        float v = tile_visibility(light, t, p, n, n_dot_l);
        if (w > 0.0) v = mix(v, tile_visibility(light, t + 1, p, n, n_dot_l), w);
        return v;
    }
#endif
    return tile_visibility(light, t, p, n, n_dot_l);
}
