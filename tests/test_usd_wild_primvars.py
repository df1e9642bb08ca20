"""USD from the wild: primvars as exporters write them (elementSize, indices), displayColor in every
interpolation, GeomSubset material bindings and non-UsdPreviewSurface materials, each through a
real render of a stage written as text, and the bad inputs each gets a located message for.

The scenes are lit by a constant DomeLight of radiance 1 alone, so a Lambertian surface of
diffuse colour k_d shows exactly k_d (renderer/gl/main_pass.py adds it to the ambient term).
"""
from __future__ import annotations

import numpy as np
import pytest

import renderer
from renderer.errors import SceneError
from renderer.scene.meshprep import flatten_primvar

from conftest import attr, camera, light, material, mesh, plane_points, prim, render, write_stage

# A 2x2 grid of unit quads in z = 0 facing +Z: faces 0 (bottom left), 1 (bottom right), 2, 3 (top).
GRID_POINTS = [(x, y, 0.0) for y in (-1.0, 0.0, 1.0) for x in (-1.0, 0.0, 1.0)]
GRID_COUNTS = [4, 4, 4, 4]
GRID_INDICES = [0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6, 4, 5, 8, 7]
FACE_COLOURS = [(0.9, 0.1, 0.1), (0.1, 0.8, 0.2), (0.2, 0.3, 0.9), (0.7, 0.7, 0.1)]
LIT = (light("DomeLight", "/Dome", None, intensity=1.0), camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0)))


def primvar(type_name: str, name: str, values, interpolation: str, *extra: str) -> str:
    """A primvar line with its interpolation (and e.g. elementSize) metadata."""
    meta = "\n".join([f'    interpolation = "{interpolation}"', *(f"    {e}" for e in extra)])
    return attr(type_name, f"primvars:{name}", values) + f" (\n{meta}\n)"


def grid(*lines: str, material_path: str | None = None) -> str:
    return mesh("/Grid", GRID_POINTS, GRID_COUNTS, GRID_INDICES, *lines, material_path=material_path)


def face_of(world: np.ndarray) -> np.ndarray:
    """Face number of the grid under each pixel's world point (-1 off the grid or near an edge)."""
    x, y = world[..., 0], world[..., 1]
    inside = (np.abs(x) < 0.95) & (np.abs(y) < 0.95) & (np.abs(x) > 0.05) & (np.abs(y) > 0.05)
    face = (x > 0).astype(int) + 2 * (y > 0).astype(int)
    return np.where(inside, face, -1)


def expected_by_face(world: np.ndarray, colours) -> tuple[np.ndarray, np.ndarray]:
    face = face_of(world)
    return face >= 0, np.asarray(colours)[np.maximum(face, 0)]


CASES = {
    "constant": (primvar("color3f[]", "displayColor", [FACE_COLOURS[1]], "constant"),
                 lambda w: (face_of(w) >= 0, np.broadcast_to(FACE_COLOURS[1], w.shape))),
    "uniform": (primvar("color3f[]", "displayColor", FACE_COLOURS, "uniform"),
                lambda w: expected_by_face(w, FACE_COLOURS)),
    # indexed: four colours stored once each, picked in reverse
    "uniform-indexed": (primvar("color3f[]", "displayColor", FACE_COLOURS[::-1], "uniform")
                        + "\n" + attr("int[]", "primvars:displayColor:indices", [3, 2, 1, 0]),
                        lambda w: expected_by_face(w, FACE_COLOURS)),
    # red = (x + 1) / 2, linear over every triangle, so interpolation reproduces it exactly
    "vertex": (primvar("color3f[]", "displayColor", [((p[0] + 1) / 2, 0.5, 0.25) for p in GRID_POINTS], "vertex"),
               lambda w: (face_of(w) >= 0, np.stack([(w[..., 0] + 1) / 2, np.full(w.shape[:2], 0.5),
                                                     np.full(w.shape[:2], 0.25)], axis=-1))),
    # each face's four corners carry that face's colour: shared points split by colour
    "faceVarying": (primvar("color3f[]", "displayColor", [c for c in FACE_COLOURS for _ in range(4)], "faceVarying"),
                    lambda w: expected_by_face(w, FACE_COLOURS)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_display_color_in_each_interpolation_is_the_diffuse_colour(tmp_path, gl_ctx, case):
    line, expect = CASES[case]
    img, r = render(write_stage(tmp_path, grid(line), *LIT), gl_ctx)
    mask, expected = expect(plane_points(r, normal=(0.0, 0.0, 1.0)))
    assert mask.sum() > 400
    np.testing.assert_allclose(img[..., :3][mask], expected[mask], atol=2e-3)
    assert r.plan.variant.vertex_color == (case not in ("constant",))
    assert not any("displayColor" in w for w in r.scene.warnings), r.scene.warnings


def test_a_scene_without_vertex_colours_compiles_no_colour_attribute(tmp_path, gl_ctx):
    img, r = render(write_stage(tmp_path, grid(), *LIT), gl_ctx)
    assert "VERTEX_COLOR" not in r.plan.defines
    assert "vertex colour attribute: no mesh has a per-vertex displayColor" in r.plan.left_out
    mask = face_of(plane_points(r, normal=(0.0, 0.0, 1.0))) >= 0
    np.testing.assert_allclose(img[..., :3][mask], np.full((mask.sum(), 3), 0.18), atol=2e-3)  # the default grey


def test_display_color_is_drawn_for_materialx_and_named_once_per_type(tmp_path, gl_ctx):
    """A MaterialX material is not UsdPreviewSurface: Storm draws the displayColor, and so does
    Luces, with one warning naming the type however many such materials there are."""
    def mtlx(path: str) -> str:
        shader = prim("Shader", "S", 'uniform token info:id = "ND_standard_surface_surfaceshader"',
                      "token outputs:out")
        return prim("Material", path, f"token outputs:mtlx:surface.connect = <{path}/S.outputs:out>", shader)

    colour = primvar("color3f[]", "displayColor", [FACE_COLOURS[2]], "constant")
    other = mesh("/Other", [(p[0] + 5.0, p[1], p[2]) for p in GRID_POINTS], GRID_COUNTS, GRID_INDICES,
                 material_path="/Mtlx2")
    img, r = render(write_stage(tmp_path, grid(colour, material_path="/Mtlx"), other, mtlx("/Mtlx"), mtlx("/Mtlx2"),
                                *LIT), gl_ctx)
    named = [w for w in r.scene.warnings if "MaterialX material, not UsdPreviewSurface" in w]
    assert len(named) == 1 and named[0].startswith("/Mtlx"), r.scene.warnings
    mask = face_of(plane_points(r, normal=(0.0, 0.0, 1.0))) >= 0
    np.testing.assert_allclose(img[..., :3][mask], np.broadcast_to(FACE_COLOURS[2], (mask.sum(), 3)), atol=2e-3)


def test_geom_subsets_bind_two_materials_to_their_faces(tmp_path, gl_ctx):
    """Faces 0 and 3 are bound to red, 1 to blue by GeomSubsets; face 2 keeps the mesh's binding."""
    def subset(name: str, faces: list[int], target: str) -> str:
        return prim("GeomSubset", name, 'uniform token elementType = "face"', 'uniform token familyName = "materialBind"',
                    attr("int[]", "indices", faces), f"rel material:binding = <{target}>",
                    meta='    prepend apiSchemas = ["MaterialBindingAPI"]')

    body = grid(subset("Red", [0, 3], "/Red"), subset("Blue", [1], "/Blue"), material_path="/Grey")
    stage = write_stage(tmp_path, body, material("/Red", diffuse=(0.8, 0.1, 0.1)),
                        material("/Blue", diffuse=(0.1, 0.2, 0.7)), material("/Grey", diffuse=(0.4, 0.4, 0.4)), *LIT)
    img, r = render(stage, gl_ctx)
    expected = [(0.8, 0.1, 0.1), (0.1, 0.2, 0.7), (0.4, 0.4, 0.4), (0.8, 0.1, 0.1)]
    mask, want = expected_by_face(plane_points(r, normal=(0.0, 0.0, 1.0)), expected)
    np.testing.assert_allclose(img[..., :3][mask], want[mask], atol=2e-3)
    mesh_ = r.scene.meshes[r.scene.instances[0].mesh]
    assert [count for _, count in mesh_.parts] == [2, 4, 2]  # triangles: rest, Red, Blue


def test_a_subset_outside_the_faces_is_a_located_error(tmp_path):
    bad = prim("GeomSubset", "Bad", 'uniform token elementType = "face"', 'uniform token familyName = "materialBind"',
               attr("int[]", "indices", [1, 9]), "rel material:binding = </Mat>",
               meta='    prepend apiSchemas = ["MaterialBindingAPI"]')
    with pytest.raises(SceneError) as err:
        renderer.load(write_stage(tmp_path, grid(bad), material(), *LIT))
    assert err.value.where == "/Grid/Bad"
    assert "GeomSubset indices: face 9 is outside the mesh's 4 faces" in str(err.value)


TILTED = [(0.6, 0.0, 0.8)] * 9  # every normal leans towards +X


@pytest.mark.parametrize("layout", ["float-elementSize-3", "indexed"])
def test_normals_with_element_size_or_indices_shade_as_plain_normals(tmp_path, gl_ctx, layout):
    """Normals written as a float[] of elementSize 3 (as Maya and Arnold exports write them), or
    indexed, shade exactly as the same normals written as a normal3f[]."""
    sun = light("DistantLight", "/Sun", None, intensity=3.0, angle=0.0)  # along -Z: onto the grid
    plain = primvar("normal3f[]", "normals", TILTED, "vertex")
    if layout == "float-elementSize-3":
        line = primvar("float[]", "normals", [c for n in TILTED for c in n], "vertex", "elementSize = 3")
    else:
        line = primvar("normal3f[]", "normals", [(0.0, 0.0, 1.0), TILTED[0]], "vertex") + "\n" + \
            attr("int[]", "primvars:normals:indices", [1] * 9)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    reference, _ = render(write_stage(tmp_path / "a", grid(plain, material_path="/Mat"), material(), sun, *LIT), gl_ctx)
    img, r = render(write_stage(tmp_path / "b", grid(line, material_path="/Mat"), material(), sun, *LIT), gl_ctx)
    assert not any("primvars:normals" in w or "NaN" in w for w in r.scene.warnings), r.scene.warnings
    np.testing.assert_allclose(img, reference, atol=1e-5)
    np.testing.assert_allclose(r.scene.meshes[0].normals, [TILTED[0]] * len(r.scene.meshes[0].normals), atol=1e-6)


WRONG_LENGTH = {
    "displayColor-uniform": (primvar("color3f[]", "displayColor", FACE_COLOURS[:3], "uniform"),
                             "/Grid: primvars:displayColor has 3 values, but uniform interpolation needs 4 elements "
                             "(one per face); primvar ignored"),
    "displayColor-faceVarying": (primvar("color3f[]", "displayColor", FACE_COLOURS * 3, "faceVarying"),
                                 "/Grid: primvars:displayColor has 12 values, but faceVarying interpolation needs 16 "
                                 "elements (one per face corner); primvar ignored"),
    "displayOpacity-vertex": (primvar("float[]", "displayOpacity", [1.0] * 4, "vertex"),
                              "/Grid: primvars:displayOpacity has 4 values, but vertex interpolation needs 9 elements "
                              "(one per point); primvar ignored"),
    "displayColor-index": (primvar("color3f[]", "displayColor", FACE_COLOURS, "uniform") + "\n"
                           + attr("int[]", "primvars:displayColor:indices", [0, 1, 2, 7]),
                           "/Grid: primvars:displayColor indices: index 7 is outside the 4 values; primvar ignored"),
    "normals-vertex": (primvar("normal3f[]", "normals", TILTED[:5], "vertex"),
                       "/Grid: primvars:normals has 5 values, but vertex interpolation needs 9 elements (one per "
                       "point); primvar ignored"),
}


@pytest.mark.parametrize("case", list(WRONG_LENGTH))
def test_a_wrong_length_primvar_is_a_located_warning_and_the_mesh_is_drawn(tmp_path, gl_ctx, case):
    line, warning = WRONG_LENGTH[case]
    img, r = render(write_stage(tmp_path, grid(line), *LIT), gl_ctx)
    assert r.scene.warnings.count(warning) == 1, r.scene.warnings
    mask = face_of(plane_points(r, normal=(0.0, 0.0, 1.0))) >= 0
    np.testing.assert_allclose(img[..., :3][mask], np.full((mask.sum(), 3), 0.18), atol=2e-3)  # default material


def test_flatten_primvar_reads_elements_of_several_vectors():
    """A vector array of elementSize 2 gives each element two vectors: the first is drawn."""
    values = np.arange(12, dtype=np.float64).reshape(4, 3)
    flat, problem = flatten_primvar(values, None, 2, "vertex", 3, 2, np.array([3]))
    assert problem is None
    np.testing.assert_array_equal(flat, values[[0, 2]])
    flat, problem = flatten_primvar(values, None, 1, "bogus", 3, 4, np.array([3]))
    assert flat is None and "interpolation 'bogus'" in problem


def test_subdivision_meshes_are_named_once_per_scene(tmp_path):
    # USD's default scheme is catmullClark: meshes that author none (conftest's mesh writes "none")
    subdivided = [mesh(path, GRID_POINTS, GRID_COUNTS, GRID_INDICES, 'uniform token subdivisionScheme = "catmullClark"',
                       material_path=None) for path in ("/Grid", "/Other")]
    flat = mesh("/Flat", GRID_POINTS, GRID_COUNTS, GRID_INDICES, material_path=None)
    scene = renderer.load(write_stage(tmp_path, *subdivided, flat, *LIT))
    notes = [w for w in scene.warnings if "subdivisionScheme" in w]
    assert notes == ["/Grid: subdivisionScheme catmullClark: drawn as the control cage with smooth normals, not "
                     "refined, as Storm draws at its default refinement level 0 (and 1 other subdivision meshes)"]
