// The inputs of the surface-model hook (docs/shaders.md). A surface model defines
//     vec3 luces_shade(Surface s, LightSample l)
// and returns the radiance the surface reflects towards the eye from that one light; the main
// pass sums it over every light that reaches the pixel. Built-in and user models alike. Textured
// inputs (docs/textures.md) are already applied to normal, diffuse_color, specular_color, exponent
// and roughness.
struct Surface {
    vec3 position;        // world space (m)
    vec3 normal;          // unit shading normal, turned towards the eye on a double-sided surface
    vec3 to_eye;          // unit direction to the eye
    float n_dot_v;        // dot(normal, to_eye)
    vec3 diffuse_color;   // UsdPreviewSurface albedo (diffuseColor, with metallic applied)
    vec3 specular_color;  // specular reflectance (specularColor, or F0 of the metallic workflow)
    float exponent;       // Blinn-Phong exponent from roughness (docs/radiometry.md)
    float roughness;      // UsdPreviewSurface roughness
    vec2 uv;              // texture coordinates (the textured material's primvar); 0 in a scene without textures
};

struct LightSample {
    int index;            // the light's record in the light block: lights[index]
    vec3 to_light;        // unit direction to the light (an area light's representative point, for the specular lobe)
    float n_dot_l;        // dot(normal, to_light); may be negative
    vec3 irradiance;      // at normal incidence from to_light (W/m^2 per channel), shadow and shadow colour applied
    vec3 cosine_irradiance;  // received, cosine included (the diffuse term's): irradiance * max(n_dot_l, 0), or an area light's exact integral
    float solid_angle;    // the area light's solid angle (sr), 0 for point-like lights
    float lobe_scale;     // an area light's lobe(to_light) * lobe_scale * irradiance is the lobe's integral over it; 1 for point-like lights
    float visibility;     // the shadow filter's result, 1 for an unshadowed light
    float diffuse;        // the light's inputs:diffuse
    float specular;       // the light's inputs:specular
};
