// Shared constants and helpers for every Luces shader.
const float PI = 3.14159265358979323846;

float saturate(float x) { return clamp(x, 0.0, 1.0); }

// The surface's normal where the main pass and the MSAA coverage pass (renderer/gl/msaa.py) both
// need it: interpolated normals can cancel (vertex normals +Y and -Y), so the facet's own is the
// fallback, turned towards the eye.
vec3 interpolated_normal(vec3 position, vec3 normal, vec3 eye) {
    vec3 facet = cross(dFdx(position), dFdy(position));
    if (dot(facet, eye - position) < 0.0) facet = -facet;
    return normalize(dot(normal, normal) > 1e-8 ? normal : facet);  // one normalize for either
}

// MSAA's coverage key (renderer/gl/msaa.py): a depth above 0 whose 10 lowest mantissa bits hold
// the normal, octahedral, 5 bits an axis; one float a sample, a quarter of a vec4's memory traffic.
const uint KEY_NORMAL_BITS = 0x3FFu;

float coverage_key(float depth, vec3 n) {
    vec2 o = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    if (n.z < 0.0) o = (1.0 - abs(o.yx)) * vec2(o.x >= 0.0 ? 1.0 : -1.0, o.y >= 0.0 ? 1.0 : -1.0);
    uvec2 q = uvec2(clamp(round((o * 0.5 + 0.5) * 31.0), 0.0, 31.0));
    return uintBitsToFloat((floatBitsToUint(depth) & ~KEY_NORMAL_BITS) | (q.x << 5) | q.y);
}

float key_depth(float key) { return uintBitsToFloat(floatBitsToUint(key) & ~KEY_NORMAL_BITS); }

vec3 key_normal(float key) {
    uint code = floatBitsToUint(key) & KEY_NORMAL_BITS;
    vec2 o = vec2(float(code >> 5), float(code & 31u)) / 31.0 * 2.0 - 1.0;
    vec3 n = vec3(o, 1.0 - abs(o.x) - abs(o.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
    return normalize(n);
}
