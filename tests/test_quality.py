"""luces quality: the sweep measures against the exact reference, the Pareto front is right, and the
settings chosen for a budget, rendered through the override layer, really meet it."""
from __future__ import annotations

import json

import numpy as np

import renderer
from renderer.cli import main
from renderer.io.exr import read_exr
from renderer.commands.quality import measured_size
from renderer.tools.quality import (AXES, QualityResult, QualitySetting, cheapest_within, default_sweep, mark_pareto,
                                    reference_frames, relative_rmse)

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
DEMO = str(ROOT / "scenes" / "courtyard.usda")


def _result(label: str, ms: float, err: float) -> QualityResult:
    return QualityResult(QualitySetting(label), ms, err, None)


def test_pareto_front_and_budget_choice():
    results = [_result("a", 10, 0.5), _result("b", 20, 0.1), _result("c", 30, 0.2), _result("d", 40, 0.01),
               _result("e", 20, 0.3)]
    mark_pareto(results)
    assert [r.setting.label for r in results if r.pareto] == ["a", "b", "d"]
    assert cheapest_within(results, 0.15).setting.label == "b"
    assert cheapest_within(results, 0.05).setting.label == "d"
    assert cheapest_within(results, 0.001) is None


def test_budget_recommendation_rendered_meets_the_budget(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scene_file = DEMO
    budget = 0.03  # at 96x54 the demo's best is 2.6% (ss4): its sphere lights are areas, and the reference's too
    code = main(["quality", scene_file, "--frames", "1", "--width", "96", "--height", "54", "--budget", str(budget),
                 "--json", "--plot", "q.png", "--write", "chosen.usda"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    chosen = report["chosen"]
    assert chosen is not None and chosen["pareto"] and chosen["relative_rmse"] <= budget
    assert (tmp_path / "q.png").stat().st_size > 0
    labels = {r["setting"]["label"] for r in report["results"]}
    assert {"defaults", "res 256", "hard", "pcss", "ss2", "1 cascade", "4 cascades", "contact 0.3 m",
            "res 2048, ss2", "msaa4"} <= labels
    # every result carries a per-light shadow mismatch for the four shadowed lights of the demo
    assert all(len(r["shadow_mismatch_percent"]) == 4 for r in report["results"])

    # Render the written override layer as a user would, and measure it independently.
    assert main(["render", "chosen.usda", "--frames", "1", "--width", "96", "--height", "54", "--float",
                 "-o", "out/c.####.exr", "--quiet"]) == 0
    pixels, _ = read_exr(tmp_path / "out" / "c.0001.exr")
    reference = reference_frames(renderer.load(scene_file), [1.0], 96, 54, None)[1.0][0]
    measured = relative_rmse(pixels.astype(np.float64), reference)
    print(f"chosen {chosen['setting']['label']}: sweep {chosen['relative_rmse']:.4f}, re-rendered {measured:.4f}")
    assert measured <= budget


def test_the_sweep_measures_at_the_size_render_would_render():
    """luces quality's size: the render's (the JSON file's resolution, else 1280x720; --width and
    --height win), or half or a quarter of it a side with --size."""
    _, job = renderer.load_with_settings(ROOT / "scenes" / "courtyard_small.json")
    assert measured_size(job, None, None, "full") == (640, 360)
    assert measured_size(job, None, None, "quarter") == (160, 90)
    assert measured_size(None, None, None, "full") == (1280, 720)
    assert measured_size(None, 800, None, "half") == (400, 360)


def test_the_sweep_has_cascades_and_contact_shadows_as_axes():
    """Every axis value of the table is swept alone (the first is the default), labelled by it."""
    scene = renderer.load(DEMO)
    sweep = default_sweep(scene)
    by_label = {s.label: s for s in sweep}
    assert by_label["defaults"] == QualitySetting("defaults")
    assert [by_label[label].cascades for label in ("1 cascade", "2 cascades", "3 cascades", "4 cascades")] == [1, 2, 3, 4]
    assert QualitySetting("x").cascades == 0  # the plan's choice: the renderer's default
    assert by_label["contact 0.3 m"].contact == 0.3
    axes = {axis.field for axis in AXES}
    assert {"cascades", "contact", "supersample", "shadow_resolution"} <= axes
    assert not any("sh order" in label for label in by_label)  # the demo has no textured dome
    assert len(by_label) == len(sweep)
