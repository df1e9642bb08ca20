"""The UsdPreviewSurface mapping of docs/radiometry.md, in one place: the rasterizer's uniforms and
the ray-cast reference's per-pixel terms both come from here, so the two cannot shade apart."""
from __future__ import annotations

import numpy as np

from .frame import MaterialState

F0_DIELECTRIC = 0.04  # UsdPreviewSurface: specular reflectance of a non-metal in the metallic workflow


def surface_terms(material: MaterialState) -> tuple[np.ndarray, np.ndarray, float]:
    """(k_d, k_s, Blinn-Phong/Phong exponent n) of a UsdPreviewSurface at one time.

    Metallic workflow: k_d = diffuseColor (1 - metallic), k_s = lerp(0.04, diffuseColor, metallic),
    metallic clamped to the spec's 0..1 (the loaders reject values outside it; a Scene built in
    Python is shaded as the nearest valid material, never with negative lobes). Specular workflow:
    k_d = diffuseColor, k_s = specularColor. Exponent n = 2/alpha^2 - 2, alpha = clamp(roughness^2, 1e-3, 1).
    """
    diffuse = np.asarray(material.diffuse_color, dtype=np.float64)
    if material.use_specular_workflow:
        k_d, k_s = diffuse, np.asarray(material.specular_color, dtype=np.float64)
    else:
        metallic = float(np.clip(material.metallic, 0.0, 1.0))
        k_d = diffuse * (1.0 - metallic)
        k_s = F0_DIELECTRIC * (1.0 - metallic) + diffuse * metallic
    alpha = float(np.clip(float(material.roughness) ** 2, 1e-3, 1.0))
    return k_d, k_s, 2.0 / alpha ** 2 - 2.0
