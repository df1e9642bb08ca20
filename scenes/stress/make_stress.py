"""Writes the stress scenes of tests/stress/ (run: python scenes/stress/make_stress.py).

Each case is one small .usda whose layer ``doc`` states what a correct renderer must show; the
tests in tests/stress/ check that statement with numbers (docs/ACCURACY.md, the stress table).
Everything is authored in metres, +Y up, except where a case is about units. Unless a case says
otherwise: a 4 m grey Lambertian ground (albedo 0.5, no specular) at y = 0, lights ``normalize``d
(a SphereLight's intensity I then gives J = I/4, a DistantLight's intensity is its irradiance E),
and SphereLights ``treatAsPoint``: these cases check the point-light path at its limits (area
lights have their own closed-form tests, tests/test_area_lights.py).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from renderer.scene.camera import look_at  # noqa: E402

HERE = Path(__file__).resolve().parent
GREY = (0.5, 0.5, 0.5)
GRAZING_ZENITH = 89.9  # degrees between the ground's normal and the direction to the sun
CLIP_RANGES = ((1e-1, 1e2), (1e-2, 1e3), (1e-3, 1e4), (1e-4, 1e5))  # (near, far) in metres
PLATE_GAP = 2e-3  # metres between the near/far cases' red plate and the ground under it
INTENSITIES = (1e-8, 1e-4, 1.0, 1e4, 1e8)
SCALES = (1e-3, 1e4)  # physical scene scales of the unit cases
EXPONENTS = (0.0, 1.0, 1e5)  # Blinn-Phong exponents of the specular cases
ORBIT_PERIOD = 20  # frames per turn of the sequence case's light
SEQUENCE_FRAMES = 1000


def tag(x: float) -> str:
    """A power of ten as it appears in file names: 1, 1e-4, 1e8."""
    e = round(math.log10(x))
    return "1" if e == 0 else f"1e{e}"


def roughness_for_exponent(n: float) -> float:
    """Inverse of docs/radiometry.md's n = 2/alpha^2 - 2, alpha = roughness^2."""
    return math.sqrt(math.sqrt(2.0 / (n + 2.0)))


# -- authoring ---------------------------------------------------------------------------------

def _gf(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*np.asarray(m, dtype=np.float64).T.reshape(-1).tolist())  # column -> Gf row vectors


class Author:
    """One stage being written; every length is multiplied by ``k`` (file units per metre of the
    case before its physical scale), so the unit cases can write the same scene at any size."""

    def __init__(self, path: Path, doc: str, meters_per_unit: float = 1.0, k: float = 1.0,
                 frames: tuple[int, int] = (1, 1)) -> None:
        self.path, self.k = path, k
        self.stage = Usd.Stage.CreateInMemory()
        self.stage.GetRootLayer().documentation = doc
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(self.stage, meters_per_unit)
        self.stage.SetStartTimeCode(frames[0])
        self.stage.SetEndTimeCode(frames[1])
        self.stage.SetDefaultPrim(UsdGeom.Xform.Define(self.stage, "/World").GetPrim())
        self.looks: dict[tuple, UsdShade.Material] = {}

    def save(self) -> None:
        self.path.write_text(self.stage.GetRootLayer().ExportToString())

    def material(self, diffuse=GREY, specular=(0.0, 0.0, 0.0), roughness: float = 0.5, metallic: float | None = None
                 ) -> UsdShade.Material:
        """UsdPreviewSurface; specular workflow unless ``metallic`` is given."""
        key = (tuple(diffuse), tuple(specular), roughness, metallic)
        if key not in self.looks:
            path = f"/World/Looks/M{len(self.looks)}"
            material = UsdShade.Material.Define(self.stage, path)
            shader = UsdShade.Shader.Define(self.stage, f"{path}/Surface")
            shader.CreateIdAttr("UsdPreviewSurface")
            inp = shader.CreateInput
            inp("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
            inp("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
            if metallic is None:
                inp("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
                inp("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*specular))
            else:
                inp("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
            material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
            self.looks[key] = material
        return self.looks[key]

    def _bind(self, prim: Usd.Prim, material: UsdShade.Material | None) -> None:
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material or self.material())

    def mesh(self, path: str, points, counts, indices, material=None, normals=None,
             interpolation: str = "vertex", double_sided: bool = False) -> UsdGeom.Mesh:
        mesh = UsdGeom.Mesh.Define(self.stage, path)
        scaled = np.asarray(points, dtype=np.float64) * self.k
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(scaled.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in counts]))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in indices]))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if normals is not None:
            mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(normals, dtype=np.float32)))
            mesh.SetNormalsInterpolation(interpolation)
        if double_sided:
            mesh.CreateDoubleSidedAttr(True)
        self._bind(mesh.GetPrim(), material)
        return mesh

    def ground(self, size: float = 4.0, y: float = 0.0, path: str = "/World/Ground", material=None) -> UsdGeom.Mesh:
        s = size / 2.0
        return self.mesh(path, [(-s, y, s), (s, y, s), (s, y, -s), (-s, y, -s)], [4], [0, 1, 2, 3], material)

    def cube(self, path: str, matrix: np.ndarray, material=None, double_sided: bool = False) -> UsdGeom.Cube:
        """A UsdGeom.Cube of edge 1 placed by a column-vector ``matrix`` (in metres)."""
        cube = UsdGeom.Cube.Define(self.stage, path)
        cube.CreateSizeAttr(1.0)
        cube.AddTransformOp().Set(_gf(self._scaled(matrix)))
        if double_sided:
            cube.CreateDoubleSidedAttr(True)
        self._bind(cube.GetPrim(), material)
        return cube

    def sphere(self, path: str, matrix: np.ndarray, material=None) -> UsdGeom.Sphere:
        sphere = UsdGeom.Sphere.Define(self.stage, path)
        sphere.CreateRadiusAttr(1.0)
        sphere.AddTransformOp().Set(_gf(self._scaled(matrix)))
        self._bind(sphere.GetPrim(), material)
        return sphere

    def _scaled(self, matrix: np.ndarray) -> np.ndarray:
        m = np.asarray(matrix, dtype=np.float64).copy()
        m[:3, :] *= self.k
        return m

    def _placed(self, prim: UsdGeom.Xformable, eye, target) -> None:
        """A rigid transform (cameras, lights): only its position carries the length scale."""
        m = look_at(np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64))
        m[:3, 3] *= self.k
        prim.AddTransformOp().Set(_gf(m))

    def camera(self, eye, target, clipping=(0.01, 100.0), focal: float = 20.0, aperture: float = 20.0,
               path: str = "/World/Camera") -> UsdGeom.Camera:
        cam = UsdGeom.Camera.Define(self.stage, path)
        self._placed(cam, eye, target)
        cam.CreateFocalLengthAttr(focal)
        cam.CreateHorizontalApertureAttr(aperture)
        cam.CreateVerticalApertureAttr(aperture)
        cam.CreateClippingRangeAttr(Gf.Vec2f(clipping[0] * self.k, clipping[1] * self.k))
        return cam

    def sphere_light(self, path: str, position, intensity: float, radius: float = 1e-3,
                     target=None) -> UsdLux.SphereLight:
        lamp = UsdLux.SphereLight.Define(self.stage, path)
        position = np.asarray(position, dtype=np.float64)
        aim = position + (0.0, -1.0, 1e-3) if target is None else target
        self._placed(lamp, position, aim)
        lamp.CreateIntensityAttr(intensity)
        lamp.CreateRadiusAttr(radius * self.k)
        lamp.CreateNormalizeAttr(True)
        lamp.CreateTreatAsPointAttr(True)
        UsdLux.ShadowAPI.Apply(lamp.GetPrim())
        return lamp

    def moving_sphere_light(self, path: str, samples: dict[float, tuple], intensity: float,
                            radius: float = 1e-3) -> UsdLux.SphereLight:
        """A sphere light translated by time samples {time: position}."""
        lamp = UsdLux.SphereLight.Define(self.stage, path)
        op = lamp.AddTranslateOp()
        for t, p in samples.items():
            op.Set(Gf.Vec3d(*(np.asarray(p, dtype=np.float64) * self.k)), t)
        lamp.CreateIntensityAttr(intensity)
        lamp.CreateRadiusAttr(radius * self.k)
        lamp.CreateNormalizeAttr(True)
        lamp.CreateTreatAsPointAttr(True)
        return lamp

    def sun(self, path: str, towards, irradiance: float, angle: float = 0.0) -> UsdLux.DistantLight:
        """A DistantLight whose +Z (the direction towards the light) is ``towards``."""
        sun = UsdLux.DistantLight.Define(self.stage, path)
        d = np.asarray(towards, dtype=np.float64)
        m = look_at(d / np.linalg.norm(d), (0.0, 0.0, 0.0))
        m[:3, 3] = 0.0
        sun.AddTransformOp().Set(_gf(m))
        sun.CreateIntensityAttr(irradiance)
        sun.CreateAngleAttr(angle)
        sun.CreateNormalizeAttr(True)
        return sun


def translate_scale(t=(0.0, 0.0, 0.0), s=(1.0, 1.0, 1.0), rotate_y: float = 0.0) -> np.ndarray:
    """Column-vector T @ Ry @ S."""
    c, n = math.cos(math.radians(rotate_y)), math.sin(math.radians(rotate_y))
    m = np.array([[c, 0, n, 0], [0, 1, 0, 0], [-n, 0, c, 0], [0, 0, 0, 1]], dtype=np.float64)
    m = m @ np.diag([*s, 1.0])
    m[:3, 3] = t
    return m


def direction(zenith: float, azimuth: float = 0.0) -> np.ndarray:
    """Unit vector ``zenith`` degrees from +Y, turned ``azimuth`` degrees about +Y from +X."""
    z, a = math.radians(zenith), math.radians(azimuth)
    return np.array([math.sin(z) * math.cos(a), math.cos(z), -math.sin(z) * math.sin(a)])


# -- the cases ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    name: str
    doc: str  # the stated expectation (the layer's doc)
    build: Callable[[Path, str], None]  # writes <folder>/<name>.usda


CASES: dict[str, Case] = {}


def _register(name: str, doc: str, build: Callable[[Author], None], **kw) -> None:
    def write(folder: Path, text: str) -> None:
        author = Author(folder / f"{name}.usda", text, **kw)
        build(author)
        author.save()
    CASES[name] = Case(name, doc, write)


def _grazing(a: Author) -> None:
    a.ground(8.0)
    a.cube("/World/Box", translate_scale((0.0, 0.25, 0.0), (0.5, 0.5, 0.5)))
    a.camera((0.0, 6.0, 2.0), (0.0, 0.0, 0.0))
    a.sun("/World/Sun", direction(GRAZING_ZENITH, 30.0), 3.0)


_register("grazing_light", f"Distant light E = 3 at {GRAZING_ZENITH} degrees from the ground's normal, a 0.5 m "
          "cube casting a shadow hundreds of metres long. Lit ground: L = 0.5/pi * 3 * cos(89.9 deg) = 8.33e-4 "
          "(no acne); shadow as the exact reference.", _grazing)


def _near_light(height: float) -> Callable[[Author], None]:
    def build(a: Author) -> None:
        a.ground()
        a.cube("/World/Box", translate_scale((0.9, 0.25, 0.2), (0.5, 0.5, 0.5)))
        a.camera((-0.8, 2.0, 2.5), (0.4, 0.0, 0.0))
        a.sphere_light("/World/Lamp", (0.0, height, 0.0), 4.0, radius=1e-5)
    return build


_register("light_1e-4_above", "Point light (J = 1) 1e-4 m above the ground: ground L = 0.5/pi * J*h/d^3 away from "
          "the cube's shadow, nothing above J/h^2 * 0.5/pi; shadows as the exact reference.", _near_light(1e-4))
_register("light_on_surface", "Point light (J = 1) exactly on the ground (h = 0): N.L = 0 on the ground, which is "
          "black (exactly 0), and lights the cube's side as E = J cos/d^2; no NaN where d -> 0.", _near_light(0.0))


def _light_in_box(a: Author) -> None:
    a.ground()
    a.cube("/World/Shell", translate_scale((0.0, 0.5, 0.0)))
    a.camera((2.5, 2.5, 3.0), (0.0, 0.3, 0.0))
    a.sphere_light("/World/Lamp", (0.1, 0.6, 0.2), 50.0, radius=0.05)


_register("light_in_box", "Point light inside a closed 1 m single-sided cube on the ground: nothing outside is lit, "
          "the image is exactly 0 (the outside faces face away from the light, the ground is shadowed).",
          _light_in_box)


def _unit_scene(intensity_scale: float) -> Callable[[Author], None]:
    """The unit cases' scene: one physical layout written at any size (Author.k)."""
    def build(a: Author) -> None:
        a.ground()
        a.cube("/World/Box", translate_scale((0.5, 0.25, 0.0), (0.5, 0.5, 0.5), rotate_y=20.0))
        a.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
        a.sphere_light("/World/Lamp", (-0.6, 1.5, 0.5), 20.0 * intensity_scale, radius=0.05)
        a.sun("/World/Sun", direction(50.0, -60.0), 0.5)
    return build


_register("scale_1", "Reference layout of the unit cases (metres, metersPerUnit 1).", _unit_scene(1.0))
for _s in SCALES:
    _doc = (f"The scale_1 scene physically scaled by {_s:g} (point-light intensity x {_s * _s:g}, so E = J/d^2 and "
            f"the image are unchanged); written {{how}}. Same image and shadows as scale_1.")
    _register(f"scale_{tag(_s)}_coords", _doc.format(how=f"with coordinates x {_s:g} and metersPerUnit 1"),
              _unit_scene(_s * _s), k=_s)
    _register(f"scale_{tag(_s)}_mpu", _doc.format(how=f"with scale_1's coordinates and metersPerUnit {_s:g}"),
              _unit_scene(_s * _s), meters_per_unit=_s)


def _clip_scene(near: float, far: float, plate_z: float = 0.0) -> Callable[[Author], None]:
    def build(a: Author) -> None:
        a.ground()
        red = a.material(diffuse=(0.8, 0.1, 0.1))
        a.mesh("/World/Plate", [(-0.6, PLATE_GAP, plate_z + 0.6), (0.6, PLATE_GAP, plate_z + 0.6),
                                (0.6, PLATE_GAP, plate_z - 0.6), (-0.6, PLATE_GAP, plate_z - 0.6)],
               [4], [0, 1, 2, 3], red)
        a.cube("/World/Box", translate_scale((-1.0, 0.25, -0.8), (0.5, 0.5, 0.5)))
        a.camera((0.0, 3.0, 4.0), (0.0, 0.0, 0.0), clipping=(near, far))
        a.sun("/World/Sun", direction(40.0, 30.0), 2.0)
    return build


for _near, _far in CLIP_RANGES:
    _register(f"clip_{tag(_near)}_{tag(_far)}",
              f"Camera clipping range {_near:g}..{_far:g} m (far/near {_far / _near:.0e}) "
              f"5 m from a red plate {PLATE_GAP * 1e3:g} mm above the grey ground: every pixel shows the surface "
              "the exact reference's ray hits (no depth fighting), shadows as the reference.",
              _clip_scene(_near, _far))


def _clip_scene_with_speck(near: float, far: float, distance: float) -> Callable[[Author], None]:
    """The clipping-range scene plus a speck of geometry ``distance`` in front of the camera, in the
    image's top-left corner: visible, so no fitting of the clipping range can skip the depths near it.
    The plate moves 1 m back, so that its centre is farther than the ground's: the main pass draws
    the ground first, and a depth buffer that cannot tell the two apart shows the ground."""
    eye, target = (0.0, 3.0, 4.0), (0.0, 0.0, 0.0)

    def build(a: Author) -> None:
        _clip_scene(near, far, plate_z=-1.0)(a)
        to_world = look_at(np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64))
        half = 0.5 * distance  # the half-width of the 20 mm / 20 mm camera's view at that distance
        corners = [(-1.0 * half, 0.6 * half), (-0.6 * half, 0.6 * half), (-0.6 * half, 1.0 * half),
                   (-1.0 * half, 1.0 * half)]
        points = [tuple(to_world[:3, :3] @ (x, y, -distance) + to_world[:3, 3]) for x, y in corners]
        a.mesh("/World/Speck", points, [4], [0, 1, 2, 3], a.material(diffuse=(0.1, 0.1, 0.8)), double_sided=True)
    return build


SPECK_DISTANCE = 2e-4  # metres from the camera to the speck of clip_1e-4_1e5_speck
_register("clip_1e-4_1e5_speck",
          f"clip_1e-4_1e5 plus a blue speck {SPECK_DISTANCE:g} m in front of the camera (top-left corner), so the "
          "depths from 2e-4 m to 6 m are all in view, and the plate, 1 m further back, is drawn after the ground: "
          "the 24-bit buffer would resolve z^2 / (near 2^24) = 1 cm at the plate, more than its "
          f"{PLATE_GAP * 1e3:g} mm gap; reversed float depth resolves it. Every pixel shows the surface the exact "
          "reference's ray hits.",
          _clip_scene_with_speck(1e-4, 1e5, SPECK_DISTANCE))


def _intensity_scene(intensity: float) -> Callable[[Author], None]:
    def build(a: Author) -> None:
        a.ground()
        a.cube("/World/Box", translate_scale((0.3, 0.25, 0.0), (0.5, 0.5, 0.5)))
        a.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
        a.sphere_light("/World/Lamp", (-0.5, 1.5, 0.3), intensity, radius=0.05)
    return build


for _i in INTENSITIES:
    _register(f"intensity_{tag(_i)}", f"Point light of intensity {_i:g} (J = I/4): the image is {_i:g} x the "
              "intensity-1 image in float32, shadows identical; half EXRs can hold 6e-8..65504 only.",
              _intensity_scene(_i))


def _specular_scene(material: Callable[[Author], UsdShade.Material]) -> Callable[[Author], None]:
    """A plane seen at 45 degrees with the light at the mirror position: the highlight's peak is
    at the image centre."""
    def build(a: Author) -> None:
        a.ground(4.0, material=material(a))
        a.camera((0.0, 2.0, 2.0), (0.0, 0.0, 0.0))
        a.sphere_light("/World/Lamp", (0.0, 2.0, -2.0), 16.0, radius=1e-3)
    return build


for _n in EXPONENTS:
    _r = roughness_for_exponent(_n)
    _register(f"specular_n{tag(_n) if _n else 0}",
              f"Blinn-Phong exponent n = {_n:g} (roughness {_r:.6f}; k_d 0.2, k_s 0.5) with the "
              "highlight at the image centre: the exact reference per pixel, L <= J/d^2 (k_d/pi + k_s).",
              _specular_scene(lambda a, r=_r: a.material((0.2, 0.2, 0.2), (0.5, 0.5, 0.5), r)))
_register("roughness_0", "Metallic workflow, metallic 1, roughness 0 (alpha clamped to 1e-3, n = 1999998; k_d 0, "
          "k_s = diffuseColor): the exact reference per pixel up to float32's n * 2^-24 in the lobe, no inf/NaN.",
          _specular_scene(lambda a: a.material((0.9, 0.6, 0.2), roughness=0.0, metallic=1.0)))
_register("roughness_1", "Metallic workflow, metallic 0, roughness 1 (n = 0: a constant lobe, k_s = 0.04): the exact "
          "reference per pixel, L <= J/d^2 (k_d/pi + k_s).",
          _specular_scene(lambda a: a.material((0.5, 0.5, 0.5), roughness=1.0, metallic=0.0)))

SLIVERS = 200  # fan triangles of the sliver ground


def _degenerate(a: Author) -> None:
    """A 4 m ground made of a fan of long thin triangles from one corner, plus zero-area ones."""
    s = 2.0
    rim = [(x, 0.0, s) for x in np.linspace(-s, s, SLIVERS // 2 + 1)] + \
          [(s, 0.0, z) for z in np.linspace(s, -s, SLIVERS // 2 + 1)[1:]]
    points = [(-s, 0.0, -s)] + rim
    tris = [(0, i, i + 1) for i in range(1, len(points) - 1)]
    n = len(points)
    points += [(0.0, 0.0, 0.0), (0.5, 0.0, 0.5), (1.0, 0.0, 1.0)]  # collinear: zero area
    tris += [(n, n + 1, n + 2), (1, 1, 2), (3, 3, 3)]  # collinear, repeated index, one point
    points += [(-1.0, 0.0, 0.5), (1.0, 0.0, 0.5), (0.0, 1e-9, 0.5)]  # a vertical sliver of height 1e-9 m
    tris += [(n + 3, n + 4, n + 5)]
    a.mesh("/World/Ground", points, [3] * len(tris), [i for t in tris for i in t])
    a.cube("/World/Box", translate_scale((0.4, 0.25, 0.3), (0.5, 0.5, 0.5)))
    a.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", (-0.5, 1.5, 0.3), 8.0)


_register("degenerate_triangles", f"The ground as {SLIVERS} sliver triangles (down to 0.03 degrees wide) plus "
          "collinear, repeated-index and 1e-9 m tall triangles: the zero-area ones are dropped with a warning, the "
          "image is the plain ground's closed form L = 0.5/pi * J cos/d^2 (no holes, no cracks) and the reference.",
          _degenerate)


def _zero_area_only(a: Author) -> None:
    a.mesh("/World/Line", [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)], [3, 3], [0, 1, 2, 1, 2, 3])
    a.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", (0.0, 1.5, 0.0), 8.0)


_register("zero_area_only", "The only mesh has nothing but zero-area triangles: a SceneError naming the file "
          "(no renderable geometry), not a crash.", _zero_area_only)


def _normals(a: Author) -> None:
    """Three quads seen from straight above: zero-length, flipped and sign-changing normals."""
    up, down, zero = (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 0.0)
    quad = [0, 1, 2, 3]

    def corners(x0: float, x1: float) -> list:
        return [(x0, 0.0, 0.5), (x1, 0.0, 0.5), (x1, 0.0, -0.5), (x0, 0.0, -0.5)]
    a.mesh("/World/ZeroLength", corners(-1.7, -0.6), [4], quad, normals=[up, zero, zero, up])
    a.mesh("/World/SignChange", corners(-0.5, 0.5), [4], quad, normals=[up, down, down, up])
    a.mesh("/World/Flipped", corners(0.6, 1.7), [4], quad, normals=[down] * 4)
    a.camera((0.0, 4.0, 1e-3), (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", (0.0, 1.0, 0.0), 8.0)


_register("normals_zero_flipped", "Authored normals: zero-length ones (repaired to the face normal, with a warning: "
          "lit like the plain quad), all flipped (shaded with N = -Y: black), and +Y/-Y across a quad (the "
          "interpolated normal is 0 on its centre line): the exact reference, no NaN.", _normals)


def _transforms(a: Author) -> None:
    """Scaled instances in front; behind them, where no shadow of theirs falls, the zero scales."""
    a.ground(6.0)
    warm = a.material((0.7, 0.4, 0.2))
    a.cube("/World/NonUniform", translate_scale((-1.0, 0.3, 0.4), (1.2, 0.6, 0.3), rotate_y=30.0), warm)
    a.sphere("/World/Squashed", translate_scale((1.0, 0.5, 0.4), (0.25, 0.5, 0.4), rotate_y=-20.0), warm)
    a.cube("/World/Mirrored", translate_scale((-0.7, 0.25, 1.4), (-0.5, 0.5, 0.5), rotate_y=15.0))
    a.cube("/World/Inverted", translate_scale((0.6, 0.3, 1.4), (-0.6, -0.6, -0.6)))
    a.sphere("/World/FlatY", translate_scale((1.4, 0.8, -1.6), (0.4, 0.0, 0.4)))
    a.cube("/World/Vanished", translate_scale((-1.5, 0.5, -1.5), (0.0, 0.0, 0.0)))
    a.camera((0.0, 3.5, 3.5), (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", (0.3, 2.5, 0.4), 60.0, radius=0.02)
    a.sun("/World/Sun", direction(35.0, 120.0), 1.0)


_register("transforms", "Non-uniform (1.2, 0.6, 0.3), mirrored (-1, 1, 1), inverted (-1, -1, -1) and zero scales "
          "(a sphere flattened to y-scale 0 at 0.8 m, a cube scaled to 0): the first three shade and shadow as the "
          "exact reference; the zero-scale ones are neither seen nor cast shadows.", _transforms)


def _camera_inside(double_sided: bool) -> Callable[[Author], None]:
    def build(a: Author) -> None:
        a.ground()
        a.cube("/World/Room", translate_scale((0.0, 1.5, 0.0), (1.0, 1.0, 1.0)), double_sided=double_sided)
        a.camera((0.1, 1.5, 0.2), (0.3, 0.0, -1.0), focal=12.0)
        a.sun("/World/Sun", direction(30.0, 40.0), 2.0)
    return build


_register("camera_inside_shell", "Camera inside a closed single-sided 1 m cube at 1.5 m: every face is a back face "
          "and culled, the camera sees the ground outside, lit and with the cube's shadow, as the exact reference.",
          _camera_inside(False))
_register("camera_inside_room", "Camera inside a closed double-sided 1 m cube under the sun: the inside is in "
          "shadow or faces away, so the exact image is 0. The shadow map agrees by the shadow metric (< 0.5 %) and "
          "lights nothing farther than 1.2 shadow texels from an inside edge (a PCF tap on the floor next to a "
          "sun-side wall straddles the box's silhouette in the map); elsewhere the image is exactly 0.",
          _camera_inside(True))


def _light_at_camera(a: Author) -> None:
    eye = np.array([0.5, 2.5, 3.0])
    a.ground()
    a.cube("/World/Box", translate_scale((0.0, 0.3, 0.0), (0.6, 0.6, 0.6), rotate_y=30.0))
    a.sphere("/World/Ball", translate_scale((-0.9, 0.35, 0.5), (0.35, 0.35, 0.35)))
    a.camera(eye, (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", eye, 40.0, radius=1e-3, target=(0.0, 0.0, 0.0))
    a.sun("/World/Sun", eye, 1.0)


_register("light_at_camera", "A point light at the camera's eye and a distant light along its view axis: every "
          "visible surface sees both (shadow AOV 1 wherever N.L > 0), the image is the exact reference.",
          _light_at_camera)

JUMP_FROM, JUMP_TO = (-1.5, 1.5, 0.0), (1.5, 1.5, 0.2)


def _jump(a: Author) -> None:
    a.ground()
    a.cube("/World/Box", translate_scale((0.0, 0.25, 0.0), (0.5, 0.5, 0.5)))
    a.camera((0.0, 3.5, 3.0), (0.0, 0.0, 0.0))
    a.moving_sphere_light("/World/Lamp", {1.0: JUMP_FROM, 5.0: JUMP_FROM, 6.0: JUMP_TO, 10.0: JUMP_TO}, 20.0)


_register("light_jump", "A point light held at x = -1.5 m on frames 1-5 jumps to x = +1.5 m on frame 6: each frame's "
          "shadow is that frame's exact reference shadow (no stale shadow map), with or without map reuse.", _jump,
          frames=(1, 10))

STIFF_AT, STIFF_STEP = 5.0, 1e-3  # the stiff curve's jump happens between these time codes


def _stiff(a: Author) -> None:
    a.ground()
    box = UsdGeom.Cube.Define(a.stage, "/World/Box")
    box.CreateSizeAttr(0.5)
    op = box.AddTranslateOp()
    for t, x in ((1.0, -1.0), (STIFF_AT, -1.0), (STIFF_AT + STIFF_STEP, 1.0), (10.0, 1.0)):
        op.Set(Gf.Vec3d(x * a.k, 0.25 * a.k, 0.0), t)
    a._bind(box.GetPrim(), None)
    a.camera((0.0, 3.5, 3.0), (0.0, 0.0, 0.0))
    a.sphere_light("/World/Lamp", (0.0, 2.0, 0.5), 20.0)


_register("stiff_motion", f"A shadow-casting cube moves 2 m in {STIFF_STEP:g} time codes (from {STIFF_AT:g}): at "
          "every time, integer or not, its position is USD's linear interpolation of the authored samples (no "
          "overshoot) and the shadow is that time's exact reference shadow.", _stiff, frames=(1, 10))


def _orbit(a: Author) -> None:
    a.ground()
    a.cube("/World/Box", translate_scale((0.0, 0.25, 0.0), (0.5, 0.5, 0.5)))
    a.camera((0.0, 3.0, 3.0), (0.0, 0.0, 0.0))
    pivot = UsdGeom.Xform.Define(a.stage, "/World/Orbit")
    op = pivot.AddRotateYOp()
    for t in range(1, SEQUENCE_FRAMES + 1):
        op.Set(360.0 / ORBIT_PERIOD * ((t - 1) % ORBIT_PERIOD), float(t))
    lamp = UsdLux.SphereLight.Define(a.stage, "/World/Orbit/Lamp")
    lamp.AddTranslateOp().Set(Gf.Vec3d(1.2, 1.5, 0.0))
    lamp.CreateIntensityAttr(20.0)
    lamp.CreateRadiusAttr(1e-3)
    lamp.CreateNormalizeAttr(True)
    lamp.CreateTreatAsPointAttr(True)


_register("sequence_orbit", f"A point light orbiting a cube once every {ORBIT_PERIOD} frames for {SEQUENCE_FRAMES} "
          "frames: a shadow pass every frame, memory and GL objects flat after the first frames, frame t and "
          f"t + {ORBIT_PERIOD} bit-identical (no drift).", _orbit, frames=(1, SEQUENCE_FRAMES))


def write_all(folder: Path = HERE) -> list[Path]:
    """Write every case into ``folder``; returns the files."""
    folder.mkdir(parents=True, exist_ok=True)
    for c in CASES.values():
        c.build(folder, c.doc)
    return [folder / f"{name}.usda" for name in CASES]


if __name__ == "__main__":
    for path in write_all():
        print(f"wrote {path.relative_to(HERE.parents[1])} ({path.stat().st_size / 1024:.1f} KB)")
