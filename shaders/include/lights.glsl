// The light block: one std140 struct per light, declared in renderer/blocks.py and packed by
// renderer/gl/light_block.py (SHADOWED_SLOTS lights with a shadow map first, then the rest).
#include "generated/LightBlock.glsl"
#ifdef LIGHT_IES
#include "ies.glsl"
#endif

// Irradiance at normal incidence arriving from light `i` at point `p`, and the unit direction to it.
// Members are read one by one: copying the whole struct out of the block costs a CPU rasterizer dearly.
vec3 incident(int i, vec3 p, out vec3 to_light) {
    vec4 position = lights[i].position;
    vec4 axis_cos_outer = lights[i].axis_cos_outer;
    // One formula for every kind, no branch (a CPU rasterizer would run both sides): a distant
    // light's d is its unit direction, so 1/|d|^2 = 1 and its cone and focus are off in the block.
    vec3 d = position.xyz - p * position.w;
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
    // ShapingAPI focus (at an area light's centre: shaders/include/area_lights.glsl spreads it).
    float focus = lights[i].cone.y;
    if (focus > 0.0) shaping *= pow(max(cos_axis, 0.0), focus);
#endif
#ifdef LIGHT_IES
    shaping *= ies_factor(i, -to_light, axis_cos_outer.xyz);
#endif
    return lights[i].color_diffuse.rgb * (shaping * inv_dist * inv_dist);
}

#ifdef USER_LIGHT_MODELS
// The light-model contract (docs/shaders.md): a light model defines
//     vec3 luces_light(int light, vec3 position, out vec3 to_light)
// and returns the irradiance at normal incidence light `light` sends to `position` (shadows
// come after), with the unit direction to it; it may call incident() for the built-in value.
#include "luces/user_light_models.glsl"
#endif

// Light i's irradiance at p from its model: the built-in one, or the user's (lights[i].model.x > 0).
vec3 light_incident(int i, vec3 p, out vec3 to_light) {
#ifdef USER_LIGHT_MODELS
    int model = int(lights[i].model.x);
    if (model > 0) return user_light(model, i, p, to_light);
#endif
    return incident(i, p, to_light);
}
