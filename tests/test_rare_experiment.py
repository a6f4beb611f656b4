"""`run_rare` on the tiny synthetic world: both arms end to end, the frozen stage, the rare-free source, stage
markers (a re-run skips finished stages), world seeds."""

import json
from pathlib import Path

import pytest
import torch

from pc2d.models2d.checkpoint import load_segmenter
from pc2d.rare.camera_data import camera_dataset
from pc2d.rare.config import CameraDataConfig
from pc2d.models2d.transfer import freeze_first_stage
from pc2d.rare.experiment import STAGES, check_no_rare, run_rare


def test_camera_masks_of_the_synthetic_world(sk_tiny, ns_tiny) -> None:
    kitti = camera_dataset(CameraDataConfig(format="semantickitti", root=str(sk_tiny), height=32, width=64), "rare",
                           train=False)
    assert len(kitti) == 12
    labels = torch.stack([kitti[i]["label"] for i in range(len(kitti))])
    assert (labels == 1).any() and (labels == 2).any()  # traffic signs and road markings are in the masks
    nusc = camera_dataset(CameraDataConfig(format="nuscenes", root=str(ns_tiny), height=32, width=64), "common10",
                          train=False)
    assert len(nusc) == 3  # CAM_FRONT on the 3 key frames
    assert nusc[0]["image"].shape == (3, 32, 64) and int(nusc[0]["label"].max()) <= 10


@pytest.fixture(scope="module")
def tiny_rare(tmp_path_factory, ns_tiny) -> tuple[Path, dict, list[str], list[str]]:
    """One tiny run in ``<base>/seed-0`` (the folder of world seed 0 of a multi-seed run); its target (simulated:
    sequences 10 and 00) has a validation part, 10."""
    out = tmp_path_factory.mktemp("rare") / "seed-0"
    overrides = [f"source.root={ns_tiny}"]
    lines: list[str] = []
    return out, run_rare("rare_tiny", out, overrides, echo=lines.append), lines, overrides


def test_tiny_run_prints_both_arms(tiny_rare) -> None:
    out, result, lines, _ = tiny_rare
    table = lines[-1]
    assert "baseline: camera-only 2D model" in table and "method: PC2D pre-training + camera fine-tuning" in table
    saved = json.loads((out / "rare.json").read_text())
    for arm in ("baseline", "method"):
        assert isinstance(saved[arm]["iou"], float) and 0.0 <= saved[arm]["iou"] <= 100.0
        assert f"{saved[arm]['iou']:>6.1f}" in table
        assert saved[arm]["gt_points"] > 0  # the target's 3D ground truth has traffic signs (evaluation only)
        assert saved[arm]["iterations"] == 12
        assert json.loads((out / arm / "scores.json").read_text()) == saved[arm]
        assert 0.0 <= saved[arm]["val"]["iou"] <= 100.0 and saved[arm]["val"]["gt_points"] > 0
        assert saved[arm]["val"]["gt_points"] != saved[arm]["gt_points"]  # two parts, scored apart
    assert saved["val_scenes"] and all(n.startswith("10_") for n in saved["val_scenes"])
    assert saved["target_scenes"] and all(n.startswith("00_") for n in saved["target_scenes"])
    assert "val IoU" in table
    assert saved["class"] == "traffic_sign"
    assert set(saved["timings_s"]) == set(saved["cpu_s"]) == {s.name for s in STAGES}

    clean = [Path(d) for d in _marker(out, "scenes/source_norare")["result"]["scenes"]]
    assert clean and all(d.parent == out / "scenes" / "source_norare" for d in clean)
    check_no_rare(clean, "common10", "traffic_sign")

    pre, pre_meta = load_segmenter(out / "method" / "pretrain" / "checkpoint.pt")
    tuned, tuned_meta = load_segmenter(out / "method" / "finetune" / "checkpoint.pt")
    assert (pre.num_classes, tuned.num_classes) == (11, 3)
    assert pre_meta["taxonomy"] == "common10" and tuned_meta["taxonomy"] == "rare"
    frozen = set(freeze_first_stage(tuned))
    a, b = pre.state_dict(), tuned.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in frozen)
    assert any(not torch.equal(a[k], b[k]) for k in a if k not in frozen and a[k].shape == b[k].shape)


def _marker(out: Path, stage: str) -> dict:
    return json.loads((out / stage / "stage.json").read_text())


def test_rerun_skips_finished_stages(tiny_rare) -> None:
    out, result, _, overrides = tiny_rare
    markers = {s.name: out / s.name / "stage.json" for s in STAGES}
    assert all(m.exists() for m in markers.values())
    files = [*markers.values(), *out.rglob("checkpoint.pt")]
    stamps = {p: p.stat().st_mtime_ns for p in files}
    again = run_rare("rare_tiny", out, overrides, echo=lambda s: None)
    assert {p: p.stat().st_mtime_ns for p in files} == stamps  # every stage skipped
    assert again["method"]["iou"] == result["method"]["iou"] and again["timings_s"] == result["timings_s"]

    markers["score"].unlink()  # an unfinished stage runs again, alone
    again = run_rare("rare_tiny", out, overrides, echo=lambda s: None)
    assert markers["score"].exists() and again["baseline"] == result["baseline"]
    assert {p: p.stat().st_mtime_ns for p in files if p != markers["score"]} == \
        {p: t for p, t in stamps.items() if p != markers["score"]}


def test_seeds_give_mean_and_spread_per_arm(tiny_rare) -> None:
    from typer.testing import CliRunner

    from pc2d.cli import app
    from pc2d.sim.rerun import RECORD

    out, _, _, overrides = tiny_rare
    base = out.parent  # seed 0 is the fixture's run: skipped
    run = CliRunner().invoke(app, ["rare", "rare_tiny", "--out", str(base), "--seeds", "0,1", *overrides])
    assert run.exit_code == 0, run.output
    agg = json.loads((base / "rare_seeds.json").read_text())
    runs = [json.loads((base / f"seed-{k}" / "rare.json").read_text()) for k in (0, 1)]
    assert agg["seeds"] == [0, 1]
    for arm in ("baseline", "method"):
        assert agg["arms"][arm]["iou"]["values"] == [r[arm]["iou"] for r in runs]
        assert agg["val"]["arms"][arm]["iou"]["values"] == [r[arm]["val"]["iou"] for r in runs]
    cameras = [json.loads((base / f"seed-{k}" / "worlds" / "camera" / RECORD).read_text()) for k in (0, 1)]
    assert [c["config"]["seed"] for c in cameras] == [3, 4]  # the camera world's seed shifted by the world seed
    report = (base / "rare_seeds.md").read_text()
    assert "world seeds [0, 1]" in report and "±" in report and "gain (method - baseline)" in report
    assert "## validation part" in report


@pytest.mark.parametrize("preset", ["rare_demo", "paper"])
def test_the_arms_vote_with_their_2d_model_alone(preset: str) -> None:
    """No 3D prior in either arm, even on a fusion preset that has one (rare_demo's: fusion/demo)."""
    from pc2d.rare.experiment import arm_fusion_config, load_rare_config

    cfg = load_rare_config(preset)
    for arm in ("baseline", "method"):
        fcfg = arm_fusion_config(cfg, arm)
        assert fcfg.prior_weight == 0.0 and fcfg.modalities == []

