"""Pre-21.02 UsdLux light attributes (``intensity``, ``radius``, ``shaping:cone:angle`` ... without
``inputs:``), as OpenUSD's own examples still hold them (usdPhysicsBoxOnBox and seven others):
read as their ``inputs:`` forms with one deprecation warning per stage; ``inputs:`` wins where both
are authored. Rendered for real against the same lights written with ``inputs:`` names."""
from __future__ import annotations

import numpy as np

from conftest import attr, camera, ground, material, prim, render, write_stage
from renderer.io.usd import load_usd

# The lights of usdPhysicsBoxOnBox's style: a DistantLight with ShapingAPI applied and its inputs
# written without the prefix, turned by rotateXYZ; plus a shaped, shadowless SphereLight.
OLD = {"angle": ("float", 0.53), "color": ("color3f", (1.0, 0.9, 0.8)), "intensity": ("float", 3000.0),
       "exposure": ("float", -1.0)}
SPHERE = {"radius": ("float", 0.2), "intensity": ("float", 40.0), "normalize": ("bool", True),
          "color": ("color3f", (0.5, 1.0, 0.5)), "shaping:cone:angle": ("float", 40.0),
          "shaping:cone:softness": ("float", 0.2), "shadow:enable": ("bool", False)}


def lights(prefix: str) -> list[str]:
    def lines(inputs: dict) -> list[str]:
        return [attr(t, prefix + name, v) for name, (t, v) in inputs.items()]

    shaping = '    prepend apiSchemas = ["ShapingAPI"]'
    distant = prim("DistantLight", "/DistantLight", *lines(OLD), "float3 xformOp:rotateXYZ = (315, 45, 0)",
                   'uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]', meta=shaping)
    sphere = prim("SphereLight", "/Bulb", *lines(SPHERE), "double3 xformOp:translate = (0.5, 1.5, 0.5)",
                  "float3 xformOp:rotateXYZ = (-90, 0, 0)",
                  'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]',
                  meta='    prepend apiSchemas = ["ShapingAPI", "ShadowAPI"]')
    return [distant, sphere]


def stage(folder, prefix: str, *extra: str):
    box = prim("Cube", "/Box", "double size = 1", "double3 xformOp:translate = (0, 0.5, 0)",
               'uniform token[] xformOpOrder = ["xformOp:translate"]', "rel material:binding = </Mat>",
               meta='    prepend apiSchemas = ["MaterialBindingAPI"]')
    return write_stage(folder, ground(), box, material(diffuse=(0.5, 0.5, 0.5)), camera(), *lights(prefix), *extra,
                       name=f"lights_{prefix.strip(':') or 'old'}.usda")


def test_old_names_render_as_bright_as_their_inputs_twins(tmp_path, gl_ctx):
    old, new = stage(tmp_path, ""), stage(tmp_path, "inputs:")
    img_old, r_old = render(old, gl_ctx)
    img_new, r_new = render(new, gl_ctx)
    rgb = img_new[..., :3].astype(np.float64)
    assert rgb.mean() > 0.01, "the twin itself must be lit"
    lit = rgb > 1e-3 * rgb.max()
    assert lit.mean() > 0.5
    assert np.allclose(img_old[..., :3], rgb, rtol=1e-5, atol=1e-7 * rgb.max())
    warned = [w for w in r_old.scene.warnings if "pre-21.02" in w]
    assert len(warned) == 1, r_old.scene.warnings  # one per stage, however many attributes
    assert warned[0].startswith("/DistantLight.intensity and 10 more light attributes")
    assert not [w for w in r_new.scene.warnings if "pre-21.02" in w]


def test_inputs_name_wins_where_both_are_authored(tmp_path):
    both = prim("SphereLight", "/L", attr("float", "intensity", 100.0), attr("float", "inputs:intensity", 2.0),
                attr("float", "radius", 0.3))
    scene = load_usd(write_stage(tmp_path, ground(), material(), camera(), both))
    light = scene.lights[0]
    assert float(light.intensity.at(1.0)) == 2.0
    assert abs(float(light.radius.at(1.0)) - 0.3) < 1e-7  # only the old name authored: it is read
    warned = [w for w in scene.warnings if "pre-21.02" in w]
    assert warned == [w for w in warned if w.startswith("/L.radius:")] and len(warned) == 1


def test_old_names_animate(tmp_path):
    animated = prim("SphereLight", "/L", attr("float", "intensity", {1.0: 1.0, 3.0: 5.0}))
    scene = load_usd(write_stage(tmp_path, ground(), material(), camera(), animated, start=1.0, end=3.0))
    assert abs(float(scene.lights[0].intensity.at(2.0)) - 3.0) < 1e-6
