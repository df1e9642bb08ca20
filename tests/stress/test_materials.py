"""Stress cases about materials: Blinn-Phong exponents 0, 1 and 1e5 and the roughness extremes 0 and
1 (docs/radiometry.md: n = 2/alpha^2 - 2, alpha = clamp(roughness^2, 1e-3, 1))."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import record, run_case
from make_stress import EXPONENTS, tag
from renderer.reference import surface_terms
from renderer.scene.frame import frame_state

SIZE = 65  # odd, so the centre pixel's ray hits the mirror point, where the lobe peaks
FLOAT_ULPS = 4  # allowed float32 rounding of N.H, in units of 2^-24

CASES = {f"specular_n{tag(n) if n else 0}": n for n in EXPONENTS}
CASES.update(roughness_0=2.0 / 1e-3 ** 2 - 2.0, roughness_1=0.0)


@pytest.mark.parametrize("name", list(CASES))
def test_specular_lobe_matches_the_reference(gl_ctx, tmp_path, record_property, name):
    """The authored roughness maps to the intended n (1e-6 relative, float32 roughness); every pixel
    is the reference's within FLOAT_ULPS * n * 2^-24 of the specular peak k_s J/d^2 (N.H is
    float32 in the shader, and d(x^n)/x^n = n dx/x) or 1e-5, whichever is larger."""
    run = run_case(name, gl_ctx, tmp_path, record_property, size=SIZE)
    n = CASES[name]
    state = frame_state(run.scene, 1.0)
    _, k_s, exponent = surface_terms(state.materials[state.instances[0].material])
    light = state.lights[0]
    d = float(np.linalg.norm(np.asarray(light.transform)[:3, 3]))  # to the mirror point, the origin
    peak = float(np.max(k_s)) * 16.0 / 4.0 / d ** 2  # J = 16/4
    image, ref = run.frames[1.0], run.refs[1.0]
    error = float(np.max(np.abs(image[..., :3] - ref.beauty[..., :3])))
    allowed = max(FLOAT_ULPS * n * 2.0 ** -24, 1e-5) * peak
    centre = float(ref.beauty[SIZE // 2, SIZE // 2, :3].max())
    record(record_property, exponent=exponent, max_error=error, allowed=allowed, centre_reference=centre,
           centre_rendered=float(image[SIZE // 2, SIZE // 2, :3].max()))
    assert math.isclose(exponent, n, rel_tol=1e-6, abs_tol=1e-6)
    assert centre > 0.5 * peak  # the highlight is sampled
    assert error <= allowed
