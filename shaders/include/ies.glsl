// IES profiles (UsdLux ShapingAPI shaping:ies:*, docs/ies.md), compiled only with LIGHT_IES.
// Each profile is one layer of u_ies_tables (renderer/lighting/ies.py IesProfile.table): the
// vertical angle off the light's -Z from 0 to 180 degrees down the rows, the horizontal angle from
// the light's +X towards its +Y, 0 to 360 degrees, across the columns; angleScale and normalize
// are baked in. Layer 0 is all ones, for the lights without a profile.
// u_ies_frames[i]: the light in slot i's +X in world space (orthogonal to its axis) and its layer.
uniform sampler2DArray u_ies_tables;
uniform vec4 u_ies_frames[MAX_LIGHTS];

// The profile's factor on light i's emission towards `emitted` (unit, world space), `axis` its
// unit -Z: the table read bilinearly with texelFetch, exactly as renderer/lighting/ies.py evaluate().
float ies_factor(int i, vec3 emitted, vec3 axis) {
    vec4 frame = u_ies_frames[i];
    vec3 y_axis = cross(-axis, frame.xyz);  // the light's +Y = +Z x +X
    ivec3 size = textureSize(u_ies_tables, 0);
    float v = acos(clamp(dot(emitted, axis), -1.0, 1.0)) * (float(size.y - 1) / PI);
    float phi = atan(dot(emitted, y_axis), dot(emitted, frame.xyz));
    float h = (phi < 0.0 ? phi + 2.0 * PI : phi) * (float(size.x - 1) / (2.0 * PI));
    ivec2 corner = clamp(ivec2(floor(vec2(h, v))), ivec2(0), size.xy - 2);
    vec2 f = clamp(vec2(h, v) - vec2(corner), 0.0, 1.0);
    int layer = int(frame.w);
    float t00 = texelFetch(u_ies_tables, ivec3(corner, layer), 0).r;
    float t10 = texelFetch(u_ies_tables, ivec3(corner + ivec2(1, 0), layer), 0).r;
    float t01 = texelFetch(u_ies_tables, ivec3(corner + ivec2(0, 1), layer), 0).r;
    float t11 = texelFetch(u_ies_tables, ivec3(corner + ivec2(1, 1), layer), 0).r;
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}
