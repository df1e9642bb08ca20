"""A USD layer of ``luces:`` overrides over a scene: how chosen quality settings are applied."""
from __future__ import annotations

from pxr import Sdf

from ..scene import DOME, Scene, inputs


_STAGE_METADATA = ("upAxis", "metersPerUnit", "startTimeCode", "endTimeCode", "timeCodesPerSecond",
                   "framesPerSecond", "defaultPrim")


def override_layer(scene: Scene, scene_file: str, shadow: dict[str, object], supersample: int,
                   shadow_budget_mib: int = 256, source: str | None = None, msaa: int = 1) -> str:
    """usda text that sublayers ``scene_file`` and sets ``luces:shadow:*`` (``shadow``: name ->
    value, e.g. {"resolution": 1024, "filter": "pcf", "kernel": 2}; None leaves a light's own) on
    every shadow-casting light of a kind the input applies to (``cascades`` on distant lights only),
    with ``luces:supersample`` (and ``luces:msaa`` where above 1) in its layer data. Render it directly or use it as the strongest
    sublayer of a shot. ``luces:shadowBudget`` (MiB) goes to the layer data too. Stage metadata (units, up axis, time range) is copied from ``source``
    (default ``scene.source``), since a stage takes it from its root layer only."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    original = Sdf.Layer.FindOrOpen(source or scene.source)
    if original is not None:
        for key in _STAGE_METADATA:
            if original.pseudoRoot.HasInfo(key):
                layer.pseudoRoot.SetInfo(key, original.pseudoRoot.GetInfo(key))
    layer.subLayerPaths.append(scene_file)
    layer.customLayerData = {"luces:supersample": int(supersample), "luces:shadowBudget": int(shadow_budget_mib),
                             **({"luces:msaa": int(msaa)} if msaa > 1 else {})}
    types = {int: Sdf.ValueTypeNames.Int, float: Sdf.ValueTypeNames.Float, str: Sdf.ValueTypeNames.String}
    for light in scene.lights:
        if light.kind == DOME or light.extracted_from is not None or not light.path.startswith("/"):
            continue
        spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(light.path))
        for name, value in shadow.items():
            row = next((r for r in inputs.INPUTS if r.usd == f"luces:shadow:{name}"), None)
            if value is None or (row is not None and light.kind not in row.applies):
                continue
            attr = Sdf.AttributeSpec(spec, f"luces:shadow:{name}", types[type(value)])
            attr.default = value
    return layer.ExportToString()
