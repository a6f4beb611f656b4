"""End to end on the tiny synthetic world: every stage runs, writes its artifacts and the report; a second
call skips finished stages; the ablation switches change what they claim to."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pc2d.config import load_config
from pc2d.pipeline.config import ExperimentConfig

FAST = {
    "models2d": {"overrides": ["iterations=20", "data.val_views=4"]},
    "models3d": {"overrides": ["epochs=1", "finetune_iterations=4"]},
    "fusion": {"overrides": ["counts={car: 2, conic: 2, top: 1, bottom: 1}"]},
}


def tiny_config(*extra: str) -> ExperimentConfig:
    return load_config(ExperimentConfig, ["tiny", FAST], extra, group="experiments")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pc2d.pipeline.experiment import run_experiment

    out = tmp_path_factory.mktemp("e2e")
    run_experiment(tiny_config(), out)
    return out


def test_every_stage_writes_its_artifacts(tiny_run: Path) -> None:
    from pc2d.pipeline.experiment import STAGES

    for stage in STAGES:
        assert (tiny_run / stage.name / "stage.json").exists(), stage.name
    assert (tiny_run / "train_2d" / "ensemble.yaml").exists()
    labels = list((tiny_run / "pseudo_label").glob("sequences/00/predictions/*.label"))
    assert len(labels) == 12  # one pseudo-label file per target training scan
    for fig in ("iou.png", "scene.png", "pc2d_views.png", "timings.png"):
        assert (tiny_run / "report" / fig).stat().st_size > 1000, fig
    report = (tiny_run / "report.md").read_text()
    assert "![target scene](report/scene.png)" in report


def test_summary_has_every_method(tiny_run: Path) -> None:
    s = json.loads((tiny_run / "summary.json").read_text())
    assert set(s["methods"]) == {"source_only", "self_training", "pseudo_labels", "finetuned", "oracle"}
    classes = s["classes"]
    assert len(classes) == 10 and classes[0] == "car"
    for method, r in s["methods"].items():
        assert r["miou"] is None or 0.0 <= r["miou"] <= 100.0, method
        assert set(r["iou"]) == set(classes)
    assert {"simulate", "prepare", "train_2d", "pseudo_label", "finetuned"} <= set(s["timings_s"])


def test_second_run_skips_finished_stages(tiny_run: Path) -> None:
    from pc2d.pipeline.experiment import run_experiment

    before = {p: p.stat().st_mtime_ns for p in tiny_run.glob("*/stage.json")}
    ctx = run_experiment(tiny_config(), tiny_run)
    after = {p: p.stat().st_mtime_ns for p in tiny_run.glob("*/stage.json")}
    assert before == after
    assert ctx.results["evaluate"]["methods"].keys() == json.loads(
        (tiny_run / "summary.json").read_text())["methods"].keys()


def test_ablation_switches(tiny_run: Path) -> None:
    from pc2d.pipeline.ablation import stage_fusion_overrides
    from pc2d.pipeline.experiment import fusion_config
    from pc2d.pipeline.runner import Context

    ctx = Context(cfg=tiny_config(), out=tiny_run)
    cfgs = {s: fusion_config(ctx, stage_fusion_overrides(ctx, s)) for s in "abcde"}
    total = sum(cfgs["e"].counts.values())
    for s in "abc":  # car views only, same number of views
        assert cfgs[s].counts["car"] == total and sum(cfgs[s].counts.values()) == total
    assert cfgs["b"].occlusion == "none" and cfgs["c"].occlusion == cfgs["e"].occlusion != "none"
    assert cfgs["d"].counts == cfgs["e"].counts


def test_ablation_table(tiny_run: Path) -> None:
    from pc2d.pipeline.ablation import run_ablation

    rows = run_ablation(tiny_config("ablation.stages=[b,c,e]"), tiny_run)
    assert list(rows) == ["b", "c", "e"]
    assert all(r["miou"] is None or 0 <= r["miou"] <= 100 for r in rows.values())
    # with the occlusion test off, occluded points take votes too: more (point, view) pairs than with it on
    views = {s: sum(int(np.load(p).sum()) for p in (tiny_run / "ablation" / s).glob("scenes/*/seen.npy"))
             for s in ("b", "c")}
    assert views["b"] > views["c"] > 0


def test_gap_share_and_its_sentence_say_when_the_method_loses_to_source_only() -> None:
    from pc2d.report.experiment import gap_closed, gap_sentence

    def methods(source_only: float, finetuned: float, oracle: float) -> dict:
        return {"source_only": {"miou": source_only}, "finetuned": {"miou": finetuned}, "oracle": {"miou": oracle}}

    assert gap_closed(methods(10.0, 15.0, 30.0)) == pytest.approx(25.0)
    assert gap_sentence(25.0) == "The method closes 25% of the source-only -> oracle gap."
    lost = gap_closed(methods(22.4, 19.2, 44.0))
    assert lost == pytest.approx(-14.81, abs=0.01)
    assert gap_sentence(lost) == "The method falls below source-only (by 15% of the source-only -> oracle gap)."
    assert gap_closed(methods(10.0, 12.0, 10.0)) is None  # no gap to close
