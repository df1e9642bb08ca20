"""Camera exposure: UsdGeomCamera ``exposure`` with ``exposure:iso``, ``:time``, ``:fStop`` and
``:responsivity`` scale the beauty as ComputeLinearExposureScale says, ``--exposure EV`` adds
stops, AOVs stay unscaled, and the EXR records what was applied."""
from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd, UsdGeom

from conftest import attr, camera, ground, light, material, write_stage
from renderer.cli import main
from renderer.errors import SceneError
from renderer.frame_loop import Renderer, RenderSettings
from renderer.io.usd import load_usd
from renderer.reference import render as reference

SIZE = 32
DOWN = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # the light's -Z to -Y
E, ALBEDO = 2.0, 0.5
EXPOSED = {"exposure": 1.5, "exposure:iso": 400.0, "exposure:time": 0.02, "exposure:fStop": 2.8,
           "exposure:responsivity": 1.3}


def closed_form(values: dict, stops: float = 0.0) -> float:
    """time * iso * 2^(exposure + stops) * responsivity / (100 fStop^2)."""
    v = {"exposure": 0.0, "exposure:iso": 100.0, "exposure:time": 1.0, "exposure:fStop": 1.0,
         "exposure:responsivity": 1.0, **values}
    return (v["exposure:time"] * v["exposure:iso"] * 2.0 ** (v["exposure"] + stops) * v["exposure:responsivity"]
            / (100.0 * v["exposure:fStop"] ** 2))


def stage(tmp_path, values: dict, name: str = "scene.usda"):
    """A Lambertian floor under a normalized sun of irradiance E, seen by a camera with ``values``."""
    cam = camera().replace("}\n", "\n".join(f"    {attr('float', k, v)}" for k, v in values.items()) + "\n}\n", 1)
    return write_stage(tmp_path, material(diffuse=(ALBEDO,) * 3), ground(), cam,
                       light("DistantLight", "/Sun", DOWN, intensity=E, angle=0.0, normalize=True), name=name)


def floor(image: np.ndarray) -> np.ndarray:
    return image[image[..., 3] > 0.5][..., :3]


def test_closed_form_matches_usd_own_scale(tmp_path):
    path = stage(tmp_path, EXPOSED)
    usd = Usd.Stage.Open(str(path))
    cam = UsdGeom.Camera(usd.GetPrimAtPath("/Cam"))
    assert closed_form(EXPOSED) == pytest.approx(cam.ComputeLinearExposureScale(), rel=1e-6)


@pytest.mark.parametrize("values, stops", [({}, 0.0), (EXPOSED, 0.0), (EXPOSED, -2.5), ({"exposure": -3.0}, 1.0)],
                         ids=["default", "all-five", "all-five-and-stops", "stops-only"])
def test_beauty_is_scaled_by_the_closed_form(tmp_path, gl_ctx, values, stops):
    renderer = Renderer(load_usd(stage(tmp_path, values)), RenderSettings(width=SIZE, height=SIZE, exposure=stops),
                        ctx=gl_ctx)
    lit = floor(renderer.frame(1.0))
    assert len(lit) > 100
    np.testing.assert_allclose(lit, ALBEDO / math.pi * E * closed_form(values, stops), rtol=1e-5)


def test_aovs_are_not_scaled(tmp_path, gl_ctx):
    def aovs(values, stops):
        r = Renderer(load_usd(stage(tmp_path, values, f"s{stops}.usda")),
                     RenderSettings(width=SIZE, height=SIZE, exposure=stops, aovs=("N", "Z", "shadow")), ctx=gl_ctx)
        return r.frame(1.0)

    plain, exposed = aovs({}, 0.0), aovs(EXPOSED, 3.0)
    np.testing.assert_array_equal(plain[..., 3:], exposed[..., 3:])
    assert not np.allclose(plain[..., :3], exposed[..., :3])


def test_animated_exposure(tmp_path, gl_ctx):
    renderer = Renderer(load_usd(stage(tmp_path, {"exposure": {1.0: 0.0, 3.0: 2.0}})),
                        RenderSettings(width=SIZE, height=SIZE), ctx=gl_ctx, frames=[1.0, 2.0])
    first, second = floor(renderer.frame(1.0)), floor(renderer.frame(2.0))
    np.testing.assert_allclose(second, 2.0 * first, rtol=1e-5)


def test_reference_applies_the_camera_exposure(tmp_path):
    ref = reference(load_usd(stage(tmp_path, EXPOSED)), 1.0, SIZE, SIZE)
    np.testing.assert_allclose(floor(ref.beauty), ALBEDO / math.pi * E * closed_form(EXPOSED), rtol=1e-5)


def test_cli_exposure_is_recorded_in_the_exr(tmp_path):
    path = stage(tmp_path, EXPOSED)
    out = tmp_path / "out" / "f.#.exr"
    assert main(["render", str(path), "--width", str(SIZE), "--height", str(SIZE), "--frames", "1",
                 "--exposure", "-1.5", "-o", str(out), "--float", "--quiet"]) == 0
    image = oiio.ImageInput.open(str(tmp_path / "out" / "f.1.exr"))
    spec = image.spec()
    pixels = image.read_image(format="float")
    image.close()
    applied = closed_form(EXPOSED, -1.5)
    assert spec.getattribute("luces:exposure") == pytest.approx(math.log2(applied), abs=1e-5)
    assert spec.getattribute("luces:exposureScale") == pytest.approx(applied, rel=1e-5)
    np.testing.assert_allclose(floor(pixels), ALBEDO / math.pi * E * applied, rtol=1e-5)


def test_bad_exposure_is_located(tmp_path):
    with pytest.raises(SceneError) as err:
        load_usd(stage(tmp_path, {"exposure:fStop": 0.0}))
    assert err.value.where == "/Cam" and "exposure:fStop" in str(err.value)


def test_bad_exposure_stops_are_a_usage_error(capsys, tmp_path):
    code = main(["render", str(stage(tmp_path, {})), "--exposure", "nan", "-o", str(tmp_path / "f.#.exr"),
                 "--width", "8", "--height", "8", "--quiet"])
    assert code == 2 and "exposure nan" in capsys.readouterr().err


def test_validate_refuses_bad_stops_as_render_does(capsys, tmp_path):
    """``luces validate`` reports what ``luces render`` will do: the same refusal."""
    code = main(["validate", str(stage(tmp_path, {})), "--exposure", "inf"])
    err = capsys.readouterr()
    assert code != 0 and "exposure inf" in err.err + err.out  # validate exits 1 on any problem
    assert main(["validate", str(stage(tmp_path, EXPOSED, "ok.usda")), "--exposure", "-2"]) == 0
