// Oren-Nayar rough diffuse (the "qualitative" model of Oren and Nayar 1994), for clay, plaster
// and the Moon: brighter towards the light's back-scatter direction than Lambert.
uniform float u_sigma;  // surface roughness: the slope angle's standard deviation, radians

vec3 luces_shade(Surface s, LightSample l) {
    float n_dot_l = max(l.n_dot_l, 0.0);
    float n_dot_v = max(s.n_dot_v, 0.0);
    float s2 = u_sigma * u_sigma;
    float a = 1.0 - 0.5 * s2 / (s2 + 0.33);
    float b = 0.45 * s2 / (s2 + 0.09);
    // cos(phi_l - phi_v), from the light and view directions projected onto the tangent plane
    vec3 lp = l.to_light - s.normal * n_dot_l, vp = s.to_eye - s.normal * n_dot_v;
    float cos_phi = max(dot(lp, vp) * inversesqrt(max(dot(lp, lp) * dot(vp, vp), 1e-12)), 0.0);
    float sin_l = sqrt(max(1.0 - n_dot_l * n_dot_l, 0.0)), sin_v = sqrt(max(1.0 - n_dot_v * n_dot_v, 0.0));
    // sin(alpha) tan(beta), alpha = max(theta_l, theta_v), beta = min(...)
    float st = n_dot_l < n_dot_v ? sin_l * sin_v / max(n_dot_v, 1e-4) : sin_l * sin_v / max(n_dot_l, 1e-4);
    return l.irradiance * s.diffuse_color / PI * (l.diffuse * n_dot_l * (a + b * cos_phi * st));
}
