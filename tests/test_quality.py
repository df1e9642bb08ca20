"""luces quality: the sweep measures against the exact reference, the Pareto front is right, and the
settings chosen for a budget, rendered through the override layer, really meet it."""
from __future__ import annotations

import json

import numpy as np

import renderer
from renderer.cli import main
from renderer.io.exr import read_exr
from renderer.tools.quality import (QualityResult, QualitySetting, cheapest_within, mark_pareto, reference_frames,
                              relative_rmse)

DEMO = "scenes/courtyard.usda"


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
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    scene_file = str(root / DEMO)
    budget = 0.02
    code = main(["quality", scene_file, "--frames", "1", "--width", "96", "--height", "54", "--budget", str(budget),
                 "--json", "--plot", "q.png", "--write", "chosen.usda"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    chosen = report["chosen"]
    assert chosen is not None and chosen["pareto"] and chosen["relative_rmse"] <= budget
    assert (tmp_path / "q.png").stat().st_size > 0
    labels = {r["setting"]["label"] for r in report["results"]}
    assert {"pcf 256", "hard 1024", "pcss 1024", "pcf 1024 ss2"} <= labels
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
