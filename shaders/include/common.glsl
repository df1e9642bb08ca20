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
