// The light block: one std140 struct per light, packed by renderer/gl/light_block.py
// (SHADOWED_SLOTS lights with a shadow map first, then the lights without one).
// Kinds: 0 distant, 1 sphere (point), 2 rect/disk (one-sided cosine emitter at the centre).
const int KIND_DISTANT = 0;
const int KIND_SPHERE = 1;
const int KIND_AREA = 2;

struct Light {
    vec4 position_kind;    // xyz world position (m), w kind
    vec4 axis_cos_outer;   // xyz unit emission axis (distant: unit direction towards the light), w cos(cone angle)
    vec4 color_diffuse;    // rgb J (point-like) or E (distant), a inputs:diffuse
    vec4 cone;             // x cone scale 1 / (cos inner - cos outer angle), y focus, z inputs:specular, w first shadow tile (-1: none)
    vec4 shadow_color;     // rgb ShadowAPI shadow:color, a shadow:falloffGamma
    vec4 shadow_info;      // x 1 = six cube tiles, y shadow AOV channel (-1: none), z shadow:distance, w shadow:falloff
};

layout(std140) uniform LightBlock {
    ivec4 light_count;     // x end of the lights in use, y SHADOWED_SLOTS
    Light lights[MAX_LIGHTS];
};

// Irradiance at normal incidence arriving from light `i` at point `p`, and the unit direction to it.
// Members are read one by one: copying the whole struct out of the block costs a CPU rasterizer dearly.
vec3 incident(int i, vec3 p, out vec3 to_light) {
    vec4 position_kind = lights[i].position_kind;
    vec4 axis_cos_outer = lights[i].axis_cos_outer;
    vec3 emitted = lights[i].color_diffuse.rgb;
    int kind = int(position_kind.w);
    if (kind == KIND_DISTANT) {
        to_light = axis_cos_outer.xyz;
        return emitted;
    }
    vec3 d = position_kind.xyz - p;
    float inv_dist = inversesqrt(max(dot(d, d), 1e-12));  // divisions cost a CPU rasterizer dearly
    to_light = d * inv_dist;
    float cos_axis = dot(-to_light, axis_cos_outer.xyz);
    float shaping = 1.0;
    // Each feature is compiled only when some light in the scene uses it (LIGHT_* from the plan).
#ifdef LIGHT_CONES
    // ShapingAPI cone: smoothstep from the cone angle to the softened inner angle, as
    // clamp((cos - cos_outer) * scale) with the scale from renderer/gl/light_block.py.
    float t = clamp((cos_axis - axis_cos_outer.w) * lights[i].cone.x, 0.0, 1.0);
    shaping = t * t * (3.0 - 2.0 * t);
#endif
#ifdef LIGHT_FOCUS
    float focus = lights[i].cone.y;
    if (focus > 0.0) shaping *= pow(max(cos_axis, 0.0), focus);
#endif
#ifdef LIGHT_AREA
    if (kind == KIND_AREA) shaping *= max(cos_axis, 0.0);
#endif
    return emitted * (shaping * inv_dist * inv_dist);
}
