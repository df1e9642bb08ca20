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
// Specular: the lobe as an angular Gaussian about the mirror ray (brdf.glsl's lobe_sigmas), and the
// fraction of it the emitter covers: for a rect or disk (as the square of its area), the Gaussian
// carried onto the emitter's plane at the mirror ray's hit and integrated over the shape per axis;
// for a sphere, over the square of its cap's solid angle, in angle; blended with the lobe at the
// emitter's centre where the emitter is narrow against the lobe. The sample's to_light is the
// representative point of Karis 2013 (the point of the emitter nearest the mirror ray), and
// lobe_scale makes irradiance * lobe(to_light) * lobe_scale the lobe's integral over the emitter.
// A cylinder keeps Karis' normalisation W / (W + solid angle) at its representative point.
//
// Each shape's code is compiled only when the scene has that shape (AREA_RECT_LIGHTS,
// AREA_DISK_LIGHTS, AREA_SPHERE_LIGHTS, AREA_CYLINDER_LIGHTS from the plan's variant): a CPU
// rasterizer runs every side of a branch its pixels diverge on, and the polygon's corner arrays
// are its costliest part.
#ifndef LUCES_AREA_LIGHTS
#define LUCES_AREA_LIGHTS
#include "brdf.glsl"
#if defined(AREA_RECT_LIGHTS) || defined(AREA_DISK_LIGHTS) || defined(AREA_CYLINDER_LIGHTS)
#define AREA_POLYGONS
#endif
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
// The most corners a polygon of the compiled shapes has: a disk's 12-gon, a cylinder's decagon, a rect.
#if defined(AREA_DISK_LIGHTS)
#define AREA_CORNERS AREA_DISK_SIDES
#elif defined(AREA_CYLINDER_LIGHTS)
#define AREA_CORNERS 10
#else
#define AREA_CORNERS 4
#endif

// E / L of a polygon of radiance 1 with `count` vertices v[] (relative to the shaded point, in
// order) on a surface of unit normal n: Lambert's formula, E/L = 1/2 sum_edges theta (a x b)/|a x b|.n,
// over the polygon clipped to the horizon dot(n, x) >= 0 (Sutherland-Hodgman: a clipped edge becomes
// part of the horizon's great circle, which the sum then counts). theta = atan(|a x b|, a.b) keeps
// float32 accurate for the tiny edges of a distant light, where acos of a cosine near 1 is not.
#ifdef AREA_POLYGONS
float polygon_irradiance(vec3 v[AREA_CORNERS], int count, vec3 n) {
    vec3 c[AREA_CORNERS + 1];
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

#endif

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

// The standard normal distribution function, to 3e-4 (the tanh form of Page 1977).
float normal_cdf(float x) {
    float y = clamp(0.7978845608 * (x + 0.044715 * x * x * x), -10.0, 10.0);
    return 0.5 + 0.5 * tanh(y);
}

// The fraction of a Gaussian of width sigma about x that lies in [-half, half].
float gaussian_cover(float x, float half_width, float sigma) {
    float inv = 1.0 / max(sigma, 1e-9);
    return max(normal_cdf((half_width - x) * inv) - normal_cdf((-half_width - x) * inv), 0.0);
}

// The fraction of the lobe (sigmas along e_in, e_out, about the unit mirror ray r) that a rect of half
// axes a, b (centre d, all relative to the shaded point, unit emitting normal axis) covers: the
// Gaussian carried onto the rect's plane by the ray's hit there, marginal per axis.
float plane_cover(vec3 d, vec3 a, vec3 b, vec3 axis, vec3 r, vec3 e_in, vec3 e_out, vec2 sigma) {
    float towards = dot(r, axis);
    if (towards >= -1e-3) return 0.0;  // the mirror ray leaves the emitting face's half-space
    float t = dot(d, axis) / towards;
    if (t <= 0.0) return 0.0;
    vec3 hit = r * t - d;
    vec3 move_in = t * (e_in - r * (dot(e_in, axis) / towards));  // the hit's shift per radian
    vec3 move_out = t * (e_out - r * (dot(e_out, axis) / towards));
    float la = length(a), lb = length(b);
    vec3 ua = a / max(la, 1e-30), ub = b / max(lb, 1e-30);
    float sa = length(vec2(sigma.x * dot(move_in, ua), sigma.y * dot(move_out, ua)));
    float sb = length(vec2(sigma.x * dot(move_in, ub), sigma.y * dot(move_out, ub)));
    return gaussian_cover(dot(hit, ua), la, sa) * gaussian_cover(dot(hit, ub), lb, sb);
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
    float e = 0.0, omega = 0.0;
    vec3 nearest = d;
#ifdef AREA_SPHERE_LIGHTS
    if (shape == AREA_SPHERE) {
        e = sphere_irradiance(d, v.w, s.normal, omega);
        nearest = sphere_point_nearest_ray(d, v.w, mirror);
    }
#endif
#ifdef AREA_POLYGONS
    if (shape != AREA_SPHERE) {
        vec3 corners[AREA_CORNERS];
        int count = 4;
        float front = 1.0;
        vec3 side = v.xyz;
        vec3 facing_rim = vec3(0.0), rim_side = vec3(0.0);
#ifdef AREA_CYLINDER_LIGHTS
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
        } else
#endif
        {
            front = dot(d, lights[i].axis_cos_outer.xyz) < 0.0 ? 1.0 : 0.0;  // one-sided: emits along -Z only
        }
#ifdef AREA_DISK_LIGHTS
        if (shape == AREA_DISK) {
            count = AREA_DISK_SIDES;
            for (int k = 0; k < AREA_DISK_SIDES; ++k)
                corners[k] = d + AREA_DISK_CIRCUMRADIUS
                    * (u.xyz * AREA_DISK_DIRECTIONS[k].x + side * AREA_DISK_DIRECTIONS[k].y);
        } else
#endif
#ifdef AREA_CYLINDER_LIGHTS
        if (shape == AREA_CYLINDER) {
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
        } else
#endif
        {
            corners[0] = d - u.xyz - side;
            corners[1] = d + u.xyz - side;
            corners[2] = d + u.xyz + side;
            corners[3] = d - u.xyz + side;
        }
        e = front * polygon_irradiance(corners, count, s.normal);
#ifdef AREA_DISK_LIGHTS
        if (shape == AREA_DISK) {
            // On its axis exact, 2 pi (1 - cos alpha); elsewhere the projected area A cos / d^2 in its place.
            float projected = PI * length(cross(u.xyz, side)) * abs(dot(normalize(d), normalize(cross(u.xyz, side))))
                / max(dot(d, d), 1e-30);
            omega = front * 2.0 * PI * (1.0 - inversesqrt(1.0 + projected / PI));
        } else
#endif
        {
            // the rectangle's solid angle (for a cylinder: of its silhouette rectangle, the rims left out)
            vec3 a = d - u.xyz - side, b = d + u.xyz - side, c = d + u.xyz + side, e4 = d - u.xyz + side;
            omega = front * (triangle_solid_angle(a, b, c) + triangle_solid_angle(a, c, e4));
        }
#ifdef AREA_CYLINDER_LIGHTS
        if (shape == AREA_CYLINDER) {
            nearest = sphere_point_nearest_ray(segment_point_nearest_ray(d - u.xyz, d + u.xyz, mirror), v.w, mirror);
        } else
#endif
        {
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
#endif
    l.to_light = normalize(nearest);
    l.n_dot_l = dot(s.normal, l.to_light);
    l.cosine_irradiance = radiance * e;
    l.irradiance = radiance * omega;
    l.solid_angle = omega;
    // The lobe's frame: e_out across the plane of incidence, e_in in it (any pair at normal view).
    vec3 across_plane = cross(mirror, s.normal);
    float len_across = length(across_plane);
    vec3 e_out = len_across > 1e-6 ? across_plane / len_across
                                   : normalize(cross(mirror, abs(mirror.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0)));
    vec3 e_in = cross(e_out, mirror);
    vec2 sigma = lobe_sigmas(s.exponent, s.n_dot_v);
    float weight = 2.0 * PI * sigma.x * sigma.y;  // the lobe's integral over directions, peak 1
    float lobe = max(lobe_at(l.n_dot_l, s.n_dot_v, dot(l.to_light, s.to_eye), s.exponent), 1e-30);
#ifdef AREA_CYLINDER_LIGHTS
    if (shape == AREA_CYLINDER) {
        l.lobe_scale = weight / (weight + omega);
        return;
    }
#endif
    vec3 c = normalize(d);  // towards the emitter's centre
    float cover = 0.0;
#ifdef AREA_SPHERE_LIGHTS
    if (shape == AREA_SPHERE) {
        float half_width = 0.886226925 * asin(min(v.w * inversesqrt(max(dot(d, d), 1e-30)), 1.0));  // sqrt(pi)/2
        float along = dot(c, mirror);
        cover = gaussian_cover(atan(dot(c, e_in), along), half_width, sigma.x)
              * gaussian_cover(atan(dot(c, e_out), along), half_width, sigma.y) * (along > 0.0 ? 1.0 : 0.0);
    }
#endif
#if defined(AREA_RECT_LIGHTS) || defined(AREA_DISK_LIGHTS)
    if (shape == AREA_RECT || shape == AREA_DISK) {
        vec3 side = shape == AREA_DISK ? v.xyz * 0.886226925 : v.xyz;  // a disk as the square of its area
        vec3 half_u = shape == AREA_DISK ? u.xyz * 0.886226925 : u.xyz;
        cover = plane_cover(d, half_u, side, lights[i].axis_cos_outer.xyz, mirror, e_in, e_out, sigma);
    }
#endif
    // Two estimates of the lobe's integral over the emitter, blended by its size against the lobe's
    // width (the angular radius of a cap of its solid angle, 1/2 to 3/2 of the narrower sigma).
    // Wide: the Gaussian's cover. Narrow: the lobe at the centre times the solid angle, the point
    // light's value, where the Gaussian would put its own slope in the lobe's place (the demo's
    // rough ground came out dark under its sphere lights; docs/radiometry.md).
    float at_centre = lobe_at(dot(s.normal, c), s.n_dot_v, dot(c, s.to_eye), s.exponent);
    l.lobe_scale = mix(at_centre / lobe, weight * cover / max(omega * lobe, 1e-30),
                       smoothstep(0.5, 1.5, sqrt(omega / PI) / min(sigma.x, sigma.y)));
}
#endif
