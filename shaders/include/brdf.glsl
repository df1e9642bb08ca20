// Phong and Blinn-Phong lobes of docs/radiometry.md; SPECULAR_PHONG picks the original design's form.
float specular_lobe(vec3 n, vec3 to_light, vec3 to_eye, float exponent) {
#ifdef SPECULAR_PHONG
    vec3 r = reflect(-to_light, n);
    float c = max(dot(r, to_eye), 0.0);
#else
    vec3 h = normalize(to_light + to_eye);
    float c = max(dot(n, h), 0.0);
#endif
    // pow(0, 0) is undefined in GLSL: exponent 0 means a constant lobe.
    return exponent > 0.0 ? pow(c, exponent) : 1.0;
}
