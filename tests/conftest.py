"""Shared test parts: one real EGL context, small USD stages written as .usda text, and the
closed-form geometry (pixel-centre rays hitting a plane) that the lighting tests compare against.

Stages are written as text rather than built through the Sdf API so that each test shows exactly
what a user's file would hold. Matrices here are column-vector 4x4 (p' = M @ p) like the Scene;
``xform`` writes them the way USD stores them (transposed, row vectors).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

import moderngl
import numpy as np
import pytest

from renderer.gl.context import create_context
from renderer.io.usd import load_usd
from renderer.frame_loop import Renderer, RenderSettings
from renderer.scene.camera import look_at, projection_matrix, view_matrix
from renderer.scene.frame import camera_state

SIZE = 64  # default image size: every test render stays within 64..128 pixels


@pytest.fixture(scope="session")
def gl_ctx() -> Iterable[moderngl.Context]:
    """One headless GL context for the whole session (each Renderer gets it as ``ctx=``)."""
    ctx = create_context()
    yield ctx
    ctx.release()


# -- .usda text -------------------------------------------------------------------------------

def _value(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, list):  # arrays
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, (tuple, np.ndarray)):  # tuples (vectors, matrix rows)
        return "(" + ", ".join(_value(v) for v in value) + ")"
    if isinstance(value, (str, int, np.integer)):
        return str(value)
    return repr(float(value)) if math.isfinite(float(value)) else str(float(value))


def attr(type_name: str, name: str, value: Any) -> str:
    """One attribute line; a dict value is written as time samples {time: value}."""
    if isinstance(value, dict):
        samples = ", ".join(f"{t!r}: {_value(v)}" for t, v in value.items())
        return f"{type_name} {name}.timeSamples = {{{samples}}}"
    return f"{type_name} {name} = {_value(value)}"


def xform(matrix: np.ndarray | dict) -> str:
    """xformOp:transform lines for a column-vector matrix (or {time: matrix} samples)."""
    def rows(m: np.ndarray) -> str:
        g = np.asarray(m, dtype=np.float64).T  # Gf stores row vectors
        return "(" + ", ".join(_value(tuple(r)) for r in g) + ")"

    if isinstance(matrix, dict):
        samples = ", ".join(f"{t!r}: {rows(m)}" for t, m in matrix.items())
        op = f"matrix4d xformOp:transform.timeSamples = {{{samples}}}"
    else:
        op = f"matrix4d xformOp:transform = {rows(matrix)}"
    return op + '\nuniform token[] xformOpOrder = ["xformOp:transform"]'


def translate(t: Iterable[float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = tuple(t)
    return m


def prim(type_name: str, path: str, *lines: str, meta: str = "") -> str:
    """A prim at a root path ("/Name") with attribute lines and optional metadata."""
    name = path.strip("/")
    head = f'def {type_name} "{name}"' + (f" (\n{meta}\n)" if meta else "")
    body = "\n".join(f"    {ln}" for line in lines for ln in line.splitlines())
    return f"{head}\n{{\n{body}\n}}\n"


def material(path: str = "/Mat", diffuse=(0.5, 0.5, 0.5), specular=(0.0, 0.0, 0.0), roughness: float = 0.5,
             specular_workflow: bool = True, extra: Iterable[str] = ()) -> str:
    """A UsdPreviewSurface material; the default is Lambertian (specular workflow, k_s = 0)."""
    shader = prim("Shader", "S", 'uniform token info:id = "UsdPreviewSurface"',
                  attr("color3f", "inputs:diffuseColor", diffuse), attr("color3f", "inputs:specularColor", specular),
                  attr("float", "inputs:roughness", roughness),
                  attr("int", "inputs:useSpecularWorkflow", int(specular_workflow)), *extra, "token outputs:surface")
    return prim("Material", path, f"token outputs:surface.connect = <{path}/S.outputs:surface>", shader)


def mesh(path: str, points, counts, indices, *lines: str, material_path: str | None = "/Mat") -> str:
    """A UsdGeom.Mesh with optional extra lines (normals, orientation, xform ...); a polygon mesh
    (subdivisionScheme "none", as the test's flat faces are) unless the lines say otherwise."""
    body = [attr("point3f[]", "points", [tuple(p) for p in np.asarray(points, dtype=np.float64)]),
            attr("int[]", "faceVertexCounts", [int(c) for c in counts]),
            attr("int[]", "faceVertexIndices", [int(i) for i in indices]), *lines]
    if not any("subdivisionScheme" in line for line in lines):
        body.append('uniform token subdivisionScheme = "none"')
    meta = ""
    if material_path:
        body.append(f"rel material:binding = <{material_path}>")
        meta = '    prepend apiSchemas = ["MaterialBindingAPI"]'
    return prim("Mesh", path, *body, meta=meta)


def ground(path: str = "/Ground", size: float = 100.0, height: float = 0.0, material_path: str | None = "/Mat",
           *lines: str) -> str:
    """A square quad in the plane y = height facing +Y (counter-clockwise seen from above)."""
    s = size / 2.0
    pts = [(-s, height, -s), (-s, height, s), (s, height, s), (s, height, -s)]
    return mesh(path, pts, [4], [0, 1, 2, 3], *lines, material_path=material_path)


def box_mesh(lo, hi) -> tuple[np.ndarray, list[int], list[int]]:
    """8 shared corners and 6 quads, counter-clockwise seen from outside (right-handed)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    points = np.array([[(lo, hi)[(i >> k) & 1][k] for k in range(3)] for i in range(8)])
    centre = (lo + hi) / 2
    faces = []
    for axis in range(3):
        for side in (0, 1):
            quad = [i for i in range(8) if (i >> axis) & 1 == side]
            quad = [quad[0], quad[1], quad[3], quad[2]]  # a cycle round the face
            normal = np.cross(points[quad[1]] - points[quad[0]], points[quad[2]] - points[quad[0]])
            if normal @ (points[quad[0]] - centre) < 0:
                quad = quad[::-1]
            faces.append(quad)
    return points, [4] * 6, [i for f in faces for i in f]


_PLAIN_ATTRIBUTES = frozenset({"treatAsPoint", "treatAsLine"})
_INPUT_TYPES = {"color": "color3f", "normalize": "bool", "enableColorTemperature": "bool", "shadow_enable": "bool"}


def light(type_name: str, path: str, transform: np.ndarray | dict | None = None, *lines: str,
          meta: str = "", **inputs: Any) -> str:
    """A UsdLux light; keyword inputs become ``inputs:<name>``; ``shaping_cone_angle`` becomes
    ``inputs:shaping:cone:angle`` and applies ShapingAPI, ``shadow_enable`` likewise ShadowAPI;
    ``treatAsPoint`` and ``treatAsLine`` are UsdLux's plain ``bool`` attributes."""
    body = [xform(transform)] if transform is not None else []
    schemas: list[str] = []
    for key, value in inputs.items():
        if key in _PLAIN_ATTRIBUTES:  # UsdLux attributes outside the inputs: namespace
            body.append(attr("bool", key, value))
            continue
        name = f"inputs:{key}"
        for prefix, schema in (("shaping_", "ShapingAPI"), ("shadow_", "ShadowAPI")):
            if key.startswith(prefix):
                name = "inputs:" + key.replace("_", ":")
                schemas += [schema] if schema not in schemas else []
        body.append(attr(_INPUT_TYPES.get(key, "float"), name, value))
    body.extend(lines)
    if schemas:
        applied = ", ".join(f'"{s}"' for s in schemas)
        meta = "\n".join(filter(None, [meta, f"    prepend apiSchemas = [{applied}]"]))
    return prim(type_name, path, *body, meta=meta)


def camera(path: str = "/Cam", eye=(0.0, 4.0, 6.0), target=(0.0, 0.0, 0.0), focal: float = 20.0,
           aperture: float = 20.0) -> str:
    """A camera with a square aperture (so square images need no aperture fit)."""
    return prim("Camera", path, xform(look_at(eye, target)), attr("float", "focalLength", focal),
                attr("float", "horizontalAperture", aperture), attr("float", "verticalAperture", aperture),
                attr("float2", "clippingRange", (0.01, 1000.0)))


def write_stage(folder: Path, *prims: str, name: str = "scene.usda", up: str = "Y", meters_per_unit: float = 1.0,
                start: float | None = None, end: float | None = None, layer_data: dict | None = None) -> Path:
    """Write a .usda stage of ``prims`` into ``folder`` and return its path."""
    meta = [f'upAxis = "{up}"', f"metersPerUnit = {meters_per_unit!r}"]
    if start is not None:
        meta += [f"startTimeCode = {start!r}", f"endTimeCode = {end!r}"]
    if layer_data:
        entries = "; ".join(f'{"string" if isinstance(v, str) else "double3"} "{k}" = '
                            f'{chr(34) + v + chr(34) if isinstance(v, str) else _value(v)}'
                            for k, v in layer_data.items())
        meta.append(f"customLayerData = {{ {entries} }}")
    text = "#usda 1.0\n(\n" + "\n".join(f"    {m}" for m in meta) + "\n)\n\n" + "\n".join(prims)
    path = Path(folder) / name
    path.write_text(text)
    return path


# -- rendering and closed forms ---------------------------------------------------------------

def render(path: Path, ctx: moderngl.Context, t: float = 1.0, size: int = SIZE,
           **settings: Any) -> tuple[np.ndarray, Renderer]:
    """Load ``path`` and render time ``t``: (RGBA image, the Renderer)."""
    renderer = Renderer(load_usd(path), RenderSettings(width=size, height=size, **settings), ctx=ctx)
    return renderer.frame(t), renderer


def pixel_rays(renderer: Renderer, t: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """World-space origin and unit direction of each pixel-centre ray, (H, W, 3), top row first,
    from renderer/scene/camera.py's matrices."""
    w, h = renderer.settings.width, renderer.settings.height
    cam = camera_state(renderer.camera, t)
    inv = np.linalg.inv(projection_matrix(cam, w / h) @ view_matrix(cam))
    x = (np.arange(w) + 0.5) / w * 2.0 - 1.0
    y = 1.0 - (np.arange(h) + 0.5) / h * 2.0
    xx, yy = np.meshgrid(x, y)

    def unproject(z: float) -> np.ndarray:
        clip = np.stack([xx, yy, np.full_like(xx, z), np.ones_like(xx)], axis=-1) @ inv.T
        return clip[..., :3] / clip[..., 3:]

    near, far = unproject(-1.0), unproject(1.0)
    d = far - near
    return near, d / np.linalg.norm(d, axis=-1, keepdims=True)


def plane_points(renderer: Renderer, point=(0.0, 0.0, 0.0), normal=(0.0, 1.0, 0.0), t: float = 1.0) -> np.ndarray:
    """World point where each pixel-centre ray meets the plane (NaN where it does not)."""
    origin, direction = pixel_rays(renderer, t)
    n = np.asarray(normal, dtype=np.float64)
    denom = direction @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        s = ((np.asarray(point, dtype=np.float64) - origin) @ n) / denom
    s = np.where(s > 0, s, np.nan)
    return origin + s[..., None] * direction


def point_irradiance(points: np.ndarray, position, J, normal=(0.0, 1.0, 0.0)) -> np.ndarray:
    """E = J cos(theta) / d^2 (RGB) at ``points`` from a point-like light of intensity J."""
    to_light = np.asarray(position, dtype=np.float64) - points
    d2 = np.sum(to_light * to_light, axis=-1)
    cos = np.maximum(to_light @ np.asarray(normal, dtype=np.float64) / np.sqrt(d2), 0.0)
    return (cos / d2)[..., None] * np.asarray(J, dtype=np.float64)


def assert_close(actual: np.ndarray, expected: np.ndarray, rtol: float = 0.01, what: str = "image") -> None:
    """Per-pixel |a - e| <= rtol * |e| (+ 1e-6 of the peak, for pixels that should be black)."""
    expected = np.broadcast_to(expected, actual.shape)
    assert np.all(np.isfinite(actual)), f"{what}: non-finite pixels"
    atol = 1e-6 * float(np.max(np.abs(expected)))
    err = np.abs(actual - expected)
    bad = err > rtol * np.abs(expected) + atol
    worst = np.unravel_index(np.argmax(err / (np.abs(expected) + atol + 1e-30)), err.shape)
    assert not bad.any(), (f"{what}: {int(bad.sum())} of {bad.size} values off by more than {rtol:.0%}; worst at "
                           f"{worst}: got {actual[worst]:.6g}, expected {expected[worst]:.6g}")


# Lines the property tests add (how many documents or stages they generated), printed at the end of
# the run's terminal output, whatever the capture setting.
RUN_SUMMARY: list[str] = []


def pytest_terminal_summary(terminalreporter) -> None:
    for line in RUN_SUMMARY:
        terminalreporter.write_line(line)
