"""What UsdLux says that Luces does not apply is never silent: one warning per kind, naming it
(LightFilter, light:filters, VolumeLightAPI, a DomeLight's collection:lightLink, IES profiles), and
geometry with VolumeLightAPI is still drawn."""
from __future__ import annotations

from conftest import attr, camera, ground, light, material, prim, write_stage
from renderer.io.usd import load_usd


def load(tmp_path, *prims: str):
    scene = load_usd(write_stage(tmp_path, ground(), material(), camera(), *prims))
    return scene, scene.warnings


def only(warnings: list[str], text: str) -> str:
    found = [w for w in warnings if text in w]
    assert len(found) == 1, warnings
    return found[0]


def test_volume_light_geometry_is_drawn_with_a_warning(tmp_path):
    """VolumeLightAPI emission is not applied (MeshLightAPI is: tests/test_mesh_lights.py)."""
    glowing = prim("Sphere", "/Glow", "double radius = 0.5", attr("float", "inputs:intensity", 5.0),
                   meta='    prepend apiSchemas = ["VolumeLightAPI"]')
    second = prim("Cube", "/Glow2", "double size = 0.25", meta='    prepend apiSchemas = ["VolumeLightAPI"]')
    scene, warnings = load(tmp_path, glowing, second)
    assert {"/Glow", "/Glow2"} <= {inst.path for inst in scene.instances}
    assert "VolumeLightAPI emission is not applied: the Sphere is drawn" in only(warnings, "VolumeLightAPI")
    assert not [w for w in warnings if "unsupported prim type" in w]
    assert scene.lights == []


def test_light_filters_warn_once(tmp_path):
    lit = light("SphereLight", "/L", None, "rel light:filters = </Blocker>", intensity=1.0)
    blocker = prim("LightFilter", "/Blocker")
    _, warnings = load(tmp_path, lit, blocker, prim("LightFilter", "/Other"))
    assert "not applied" in only(warnings, "LightFilter")


def test_dome_light_linking_warns_once_naming_the_collection(tmp_path):
    """Light linking is applied (tests/test_light_linking.py) but for a DomeLight, whose light is
    ambient and SH for the whole frame."""
    def linked(type_name: str, path: str) -> str:
        return light(type_name, path, None, "rel collection:lightLink:excludes = </Ground>", intensity=1.0,
                     meta='    prepend apiSchemas = ["CollectionAPI:lightLink"]')

    _, warnings = load(tmp_path, linked("SphereLight", "/S"), linked("DomeLight", "/A"), linked("DomeLight", "/B"))
    assert only(warnings, "collection:lightLink of a DomeLight is not applied").startswith("/A:")


def test_default_light_linking_is_not_warned(tmp_path):
    _, warnings = load(tmp_path, light("SphereLight", "/A", None, intensity=1.0))
    assert not [w for w in warnings if "lightLink" in w]


def test_ies_profiles_shape_sphere_lights_and_warn_once_on_distant_ones(tmp_path):
    profile = "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 10\n0 90\n0\n100 50\n"
    for name in ("A", "B", "C", "D"):
        (tmp_path / f"{name}.ies").write_text(profile)
    lights = [light("SphereLight", "/A", None, "asset inputs:shaping:ies:file = @A.ies@", intensity=1.0,
                    meta='    prepend apiSchemas = ["ShapingAPI"]'),
              light("SphereLight", "/B", None, "asset shaping:ies:file = @B.ies@", intensity=1.0),  # pre-21.02 name
              prim("DistantLight", "/C", "asset inputs:shaping:ies:file = @C.ies@"),
              prim("DistantLight", "/D", "asset inputs:shaping:ies:file = @D.ies@")]
    scene, warnings = load(tmp_path, *lights)
    shaped = {lamp.path: lamp.ies for lamp in scene.lights}
    assert shaped["/A"].profile.peak == shaped["/B"].profile.peak == 100.0
    assert shaped["/C"] is None
    assert "(inputs:shaping:ies:file C.ies is not applied)" in only(warnings, "IES profiles shape")


def test_cylinder_light_is_supported(tmp_path):
    """CylinderLight is an area light now (tests/test_area_lights.py shades it): loaded, no warning."""
    scene, warnings = load(tmp_path, prim("CylinderLight", "/Tube", attr("float", "inputs:length", 2.0)),
                           prim("CylinderLight", "/Tube2"))
    assert not [w for w in warnings if "CylinderLight" in w]
    assert [(light.kind, light.length.at(1.0)) for light in scene.lights] == [("cylinder", 2.0), ("cylinder", 1.0)]
