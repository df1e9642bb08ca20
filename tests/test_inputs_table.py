"""The input table (renderer/scene/inputs.py) drives the loaders, the writer, the shadow-settings
check and docs/inputs.md: every row round-trips through ``luces convert``, the shadow settings are
checked from their rows, the filter codes are the shaders', and the loaders import no GL."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import camera, ground, light, material, translate, write_stage
from renderer.errors import SceneError
from renderer.gl.shadows import FILTER_USER
from renderer.io.usd import load_usd
from renderer.io.usd_write import write_usd
from renderer.lighting import ies
from renderer.scene import (CYLINDER, DISK, DISTANT, DOME, RECT, SPHERE, Camera, IesSettings, Instance, Light, Material,
                            Scene, ShadowSettings, Track, shapes)
from renderer.scene.inputs import ASSET, BOOL, COLOR, INPUTS, INT, TOKEN, Input, rows_for
from renderer.shadows.settings import FILTERS, SETTINGS, validate_settings

ROOT = Path(__file__).resolve().parents[1]


def test_the_loaders_import_no_gl() -> None:
    code = ("import sys, renderer.io.usd, renderer.io.json_scene, renderer.shadows.settings, renderer.shadows.atlas\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'moderngl' "
            "or m == 'renderer.gl' or m.startswith('renderer.gl.')))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"


def _other_value(row: Input, folder: Path):
    """A valid value of the row that is not its default (exact in float32); for a file, a profile or
    an image in ``folder``."""
    if row.type == ASSET and row.group != "ies":
        path = folder / "glow.exr"
        image = oiio.ImageBuf(oiio.ImageSpec(4, 2, 3, oiio.FLOAT))
        oiio.ImageBufAlgo.fill(image, (0.5, 0.25, 1.0))
        assert image.write(str(path))
        return str(path)
    if row.type == ASSET:
        path = folder / "profile.ies"
        path.write_text("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 10\n0 90\n0\n100 50\n")
        return str(path)
    if row.type == BOOL:
        return not row.default
    if row.type == TOKEN:
        return next(c for c in row.choices if c != row.default)
    if row.type == COLOR:
        return (0.25, 0.5, 0.75)
    step = 1 if row.type == INT else 0.25
    return next(v for v in (row.default + step, row.default - step) if row.range.problem(v) is None)


def _owner_of(row: Input, target):
    return {"shadow": getattr(target, "shadow", None), "ies": getattr(target, "ies", None), "": target}[row.group]


def _scene_with_every_input_changed(folder: Path) -> Scene:
    scene = Scene(source="inputs", start=1.0, end=1.0)
    scene.meshes = [shapes.cube(name="box")]
    scene.materials = [Material(name="/World/Materials/m")]
    scene.instances = [Instance(path="/World/Geometry/box", mesh=0, material=0, transform=Track.constant(np.eye(4)))]
    scene.lights = [Light(path=f"/World/Lights/{kind}", kind=kind, transform=Track.constant(np.eye(4)))
                    for kind in (DISTANT, SPHERE, RECT, DISK, CYLINDER, DOME)]
    scene.cameras = [Camera(path="/World/Cameras/cam", transform=Track.constant(np.eye(4)))]
    for applies, target in [(lamp.kind, lamp) for lamp in scene.lights] + \
            [("material", scene.materials[0]), ("camera", scene.cameras[0])]:
        ies_values = {}
        for row in rows_for(applies):
            value = _other_value(row, folder)
            if row.group == "ies":  # IesSettings is frozen: made once its values are known
                ies_values[row.scene_name] = value
                continue
            setattr(_owner_of(row, target), row.scene_name, Track.constant(value) if row.animated else value)
        if ies_values:
            target.ies = IesSettings(**ies_values, profile=ies.load(ies_values["file"]))
    return scene


def test_every_row_round_trips_through_the_usd_writer_and_reader(tmp_path: Path) -> None:
    written = _scene_with_every_input_changed(tmp_path)
    assert write_usd(written, tmp_path / "inputs.usda") == []
    read = load_usd(tmp_path / "inputs.usda")
    lights = {b.path: b for b in read.lights}
    pairs = [(a.kind, a, lights[a.path]) for a in written.lights]
    pairs += [("material", written.materials[0], next(m for m in read.materials if m.name == written.materials[0].name)),
              ("camera", written.cameras[0], read.camera(written.cameras[0].path))]
    checked = set()
    for applies, a, b in pairs:
        for row in rows_for(applies):
            want, got = getattr(_owner_of(row, a), row.scene_name), getattr(_owner_of(row, b), row.scene_name)
            if row.animated:
                want, got = want.at(1.0), got.at(1.0)
            if row.type in (TOKEN, ASSET):
                assert got == want, row.usd
            else:
                assert np.allclose(got, want, rtol=1e-6, atol=0), (applies, row.usd, got, want)
            checked.add(row.usd)
    assert checked == {row.usd for row in INPUTS}


@pytest.mark.parametrize("row", SETTINGS, ids=lambda r: r.usd)
def test_shadow_settings_are_checked_from_their_rows(row: Input) -> None:
    validate_settings(ShadowSettings(), "/L")
    bad = "soft" if row.type == TOKEN else row.range.min - 1
    with pytest.raises(SceneError) as err:
        validate_settings(ShadowSettings(**{row.scene_name: bad}), "/L", file="scene.json")
    assert str(err.value).startswith(f"scene.json:/L: attribute {row.usd} is ")
    assert err.value.hint.endswith(row.wanted())


def test_a_filter_usd_does_not_name_is_a_located_error(tmp_path: Path) -> None:
    path = write_stage(tmp_path, ground(), material(), camera(),
                       light("SphereLight", "/L", translate((0, 2, 0)), 'token luces:shadow:filter = "soft"'))
    with pytest.raises(SceneError, match=r"/L: attribute luces:shadow:filter is 'soft', not one of hard, pcf, pcss"):
        load_usd(path)


def test_the_filter_codes_are_the_shaders() -> None:
    glsl = (ROOT / "shaders" / "include" / "shadows.glsl").read_text()
    codes = {name.lower(): int(code) for name, code in re.findall(r"const int FILTER_(\w+) = (\d+);", glsl)}
    assert codes.pop("user") == FILTER_USER == len(FILTERS)  # user filters are numbered after the built-ins
    assert codes == FILTERS


def test_the_inputs_doc_has_one_line_per_row() -> None:
    lines = [ln for ln in (ROOT / "docs" / "inputs.md").read_text().splitlines() if ln.startswith("| `")]
    assert [tuple(ln.split("`")[1:4:2]) for ln in lines] == [(row.usd, row.field) for row in INPUTS]
