// Area emitters (docs/radiometry.md, "Area lights"): rect, disk, sphere and cylinder lights are
// integrated over their surface instead of shaded as a point at their centre. Compiled only when
// the plan sees such a light (LIGHT_AREA_SHAPES); the record's area_* fields (renderer/blocks.py,
// packed by renderer/gl/light_block.py) give the shape.
//
// Diffuse: the exact irradiance. A rect is a polygon (Lambert's formula, a sum over the edges of the
// polygon clipped to the surface's horizon); a disk is the equal-area 12-gon (its error against the
// true disk is in docs/radiometry.md); a sphere has the exact form factor with its horizon case
// (Snyder 1996, as in Lagarde & de Rousiers 2014); a cylinder is the hexagon of its visible side,
// facing the shaded point, as wide as the cylinder looks (the line light of Heitz & Hill 2017 with a
// width, its ends bent to the rims).
// Specular: the representative point of Karis 2013 (the point of the emitter nearest the mirror
// ray), its irradiance L * solid angle, and the lobe widening of brdf.glsl's area_lobe_scale.
#ifndef LUCES_AREA_LIGHTS
#define LUCES_AREA_LIGHTS
const int AREA_RECT = 1;
const int AREA_DISK = 2;
const int AREA_SPHERE = 3;
const int AREA_CYLINDER = 4;
#define AREA_DISK_SIDES 12
// The 12-gon's directions, and its circumradius over the disk's radius for the same area:
// sqrt(2 pi / (12 sin(2 pi / 12))).
const vec2 AREA_DISK_DIRECTIONS[AREA_DISK_SIDES] = vec2[](
    vec2(1.0, 0.0), vec2(0.866025404, 0.5), vec2(0.5, 0.866025404), vec2(0.0, 1.0),
    vec2(-0.5, 0.866025404), vec2(-0.866025404, 0.5), vec2(-1.0, 0.0), vec2(-0.866025404, -0.5),
    vec2(-0.5, -0.866025404), vec2(0.0, -1.0), vec2(0.5, -0.866025404), vec2(0.866025404, -0.5));
const float AREA_DISK_CIRCUMRADIUS = 1.023326708;

// E / L of a polygon of radiance 1 with `count` vertices v[] (relative to the shaded point, in
// order) on a surface of unit normal n: Lambert's formula, E/L = 1/2 sum_edges theta (a x b)/|a x b|.n,
// over the polygon clipped to the horizon dot(n, x) >= 0 (Sutherland-Hodgman: a clipped edge becomes
// part of the horizon's great circle, which the sum then counts). theta = atan(|a x b|, a.b) keeps
// float32 accurate for the tiny edges of a distant light, where acos of a cosine near 1 is not.
float polygon_irradiance(vec3 v[AREA_DISK_SIDES], int count, vec3 n) {
    vec3 c[AREA_DISK_SIDES + 1];
    int m = 0;
    for (int k = 0; k < count; ++k) {
        vec3 a = v[k], b = v[k + 1 == count ? 0 : k + 1];
        float da = dot(n, a), db = dot(n, b);
        if (da >= 0.0) c[m++] = a;
        if ((da >= 0.0) != (db >= 0.0)) c[m++] = a + (b - a) * (da / (da - db));
    }
    float sum = 0.0;
    for (int k = 0; k < m; ++k) {
        vec3 a = c[k], b = c[k + 1 == m ? 0 : k + 1];
        vec3 normal = cross(a, b);
        float sin_part = length(normal);  // |a||b| sin(theta)
        sum += atan(sin_part, dot(a, b)) * dot(normal, n) / max(sin_part, 1e-30);
    }
    return 0.5 * abs(sum);
}

// Solid angle of the triangle a, b, c seen from the origin (Van Oosterom & Strackee 1983).
float triangle_solid_angle(vec3 a, vec3 b, vec3 c) {
    float la = length(a), lb = length(b), lc = length(c);
    return 2.0 * atan(abs(dot(a, cross(b, c))), la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la);
}

// E / L of a sphere of radiance 1, its centre at d from the shaded point of unit normal n: the exact
// form factor, pi sin^2(alpha) cos(theta) while the whole sphere is above the horizon, else the
// closed form of its visible part; the solid angle 2 pi (1 - cos alpha) in `solid_angle`.
float sphere_irradiance(vec3 d, float radius, vec3 n, out float solid_angle) {
    float d2 = dot(d, d);
    float sin2 = radius * radius / max(d2, 1e-30);
    if (sin2 >= 1.0) {  // the point is inside the emitter: the whole hemisphere shines
        solid_angle = 2.0 * PI;
        return PI;
    }
    solid_angle = 2.0 * PI * (1.0 - sqrt(1.0 - sin2));
    float cos_theta = dot(n, d) * inversesqrt(d2);
    if (cos_theta * cos_theta > sin2) return PI * sin2 * max(cos_theta, 0.0);
    float sin_theta = sqrt(max(1.0 - cos_theta * cos_theta, 1e-12));
    float x = sqrt(1.0 / sin2 - 1.0);
    float y = clamp(-x * cos_theta / sin_theta, -1.0, 1.0);
    float s = sin_theta * sqrt(1.0 - y * y);
    return max((cos_theta * acos(y) - x * s) * sin2 + atan(s, x), 0.0);
}

// The point of the segment a..b (relative to the shaded point) nearest the unit ray r (Karis 2013).
vec3 segment_point_nearest_ray(vec3 a, vec3 b, vec3 r) {
    vec3 ab = b - a;
    float r_ab = dot(r, ab);
    float t = (dot(r, a) * r_ab - dot(a, ab)) / max(dot(ab, ab) - r_ab * r_ab, 1e-12);
    return a + ab * clamp(t, 0.0, 1.0);
}

// The point of a sphere (centre d, relative to the shaded point) nearest the unit ray r (Karis 2013).
vec3 sphere_point_nearest_ray(vec3 d, float radius, vec3 r) {
    vec3 to_ray = dot(d, r) * r - d;
    return d + to_ray * clamp(radius * inversesqrt(max(dot(to_ray, to_ray), 1e-30)), 0.0, 1.0);
}

// Light i as an area emitter at surface s: replaces the point-like sample's direction, irradiance,
// cosine_irradiance and solid_angle (shaders/include/contract.glsl). The sample's irradiance from
// incident() is J times the cone and focus at the light's centre over d^2, so the radiance is that
// times d^2 / (the area J refers to): cone, focus and a light model's value carry over.
void area_light(int i, Surface s, inout LightSample l) {
    vec4 u = lights[i].area_u;
    int shape = int(u.w);
    if (shape == 0) return;  // a point-like light in a scene with area lights
    vec4 v = lights[i].area_v;
    vec3 d = lights[i].position.xyz - s.position;
    vec3 radiance = l.irradiance * (dot(d, d) * lights[i].area_scale.x);
    vec3 mirror = reflect(-s.to_eye, s.normal);
    float e, omega;
    vec3 nearest;
    if (shape == AREA_SPHERE) {
        e = sphere_irradiance(d, v.w, s.normal, omega);
        nearest = sphere_point_nearest_ray(d, v.w, mirror);
    } else {
        vec3 corners[AREA_DISK_SIDES];
        int count = 4;
        float front = 1.0;
        vec3 side = v.xyz;
        vec3 facing_rim = vec3(0.0), rim_side = vec3(0.0);
        if (shape == AREA_CYLINDER) {
            // The side's visible part: between the silhouette lines (half-width r D / sqrt(D^2 - r^2)
            // from the axis, which subtends the cylinder's angle asin(r / D) at distance D) and the
            // front halves of both rims, each drawn as its two ends and three points at 45 degree
            // steps: a decagon, the rectangle of the silhouette when seen side-on.
            vec3 along = u.xyz * inversesqrt(max(dot(u.xyz, u.xyz), 1e-30));
            vec3 across = dot(d, along) * along - d;  // from the shaded point's foot on the axis to the point
            float D2 = dot(across, across);
            float width = v.w * sqrt(D2 / max(D2 - v.w * v.w, 1e-2 * D2));
            side = normalize(cross(along, across + vec3(1e-20))) * width;
            facing_rim = across * (v.w * inversesqrt(max(D2, 1e-30)));  // the rim point nearest the shaded point
            rim_side = side * (v.w / width);
        } else {
            front = dot(d, lights[i].axis_cos_outer.xyz) < 0.0 ? 1.0 : 0.0;  // one-sided: emits along -Z only
        }
        if (shape == AREA_DISK) {
            count = AREA_DISK_SIDES;
            for (int k = 0; k < AREA_DISK_SIDES; ++k)
                corners[k] = d + AREA_DISK_CIRCUMRADIUS
                    * (u.xyz * AREA_DISK_DIRECTIONS[k].x + side * AREA_DISK_DIRECTIONS[k].y);
        } else if (shape == AREA_CYLINDER) {
            count = 10;
            vec3 diagonal = 0.707106781 * (facing_rim + rim_side), other = 0.707106781 * (facing_rim - rim_side);
            corners[0] = d - u.xyz - side;
            corners[1] = d - u.xyz + other;
            corners[2] = d - u.xyz + facing_rim;
            corners[3] = d - u.xyz + diagonal;
            corners[4] = d - u.xyz + side;
            corners[5] = d + u.xyz + side;
            corners[6] = d + u.xyz + diagonal;
            corners[7] = d + u.xyz + facing_rim;
            corners[8] = d + u.xyz + other;
            corners[9] = d + u.xyz - side;
        } else {
            corners[0] = d - u.xyz - side;
            corners[1] = d + u.xyz - side;
            corners[2] = d + u.xyz + side;
            corners[3] = d - u.xyz + side;
        }
        e = front * polygon_irradiance(corners, count, s.normal);
        if (shape == AREA_DISK) {
            // On its axis exact, 2 pi (1 - cos alpha); elsewhere the projected area A cos / d^2 in its place.
            float projected = PI * length(cross(u.xyz, side)) * abs(dot(normalize(d), normalize(cross(u.xyz, side))))
                / max(dot(d, d), 1e-30);
            omega = front * 2.0 * PI * (1.0 - inversesqrt(1.0 + projected / PI));
        } else {
            // the rectangle's solid angle (for a cylinder: of its silhouette rectangle, the rims left out)
            vec3 a = d - u.xyz - side, b = d + u.xyz - side, c = d + u.xyz + side, e4 = d - u.xyz + side;
            omega = front * (triangle_solid_angle(a, b, c) + triangle_solid_angle(a, c, e4));
        }
        if (shape == AREA_CYLINDER) {
            nearest = sphere_point_nearest_ray(segment_point_nearest_ray(d - u.xyz, d + u.xyz, mirror), v.w, mirror);
        } else {
            // The mirror ray meets the emitter's plane (or heads along it), clamped into the shape.
            vec3 normal = lights[i].axis_cos_outer.xyz;
            float towards = -dot(mirror, normal);
            vec3 hit = mirror * (-dot(d, normal) / max(towards, 1e-3));
            hit -= normal * dot(hit - d, normal);
            vec2 at = vec2(dot(hit - d, u.xyz) / max(dot(u.xyz, u.xyz), 1e-30),
                           dot(hit - d, side) / max(dot(side, side), 1e-30));
            at = shape == AREA_DISK ? at / max(length(at), 1.0) : clamp(at, -1.0, 1.0);
            nearest = d + u.xyz * at.x + side * at.y;
        }
    }
    l.to_light = normalize(nearest);
    l.n_dot_l = dot(s.normal, l.to_light);
    l.cosine_irradiance = radiance * e;
    l.irradiance = radiance * omega;
    l.solid_angle = omega;
}
#endif
