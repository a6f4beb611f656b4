"""`pc2d taxonomy` and `pc2d evaluate` through typer's CliRunner, with hand-computed scores."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.datasets import nuscenes as ns
from pc2d.sim import nuscenes_writer as nw
from pc2d.datasets import semantickitti as sk
from pc2d.errors import DataError

runner = CliRunner()


def test_help() -> None:
    for args in (["taxonomy", "--help"], ["taxonomy", "show", "--help"], ["evaluate", "--help"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
    assert "--rule" in runner.invoke(app, ["evaluate", "--help"]).output


def test_taxonomy_show_json() -> None:
    result = runner.invoke(app, ["taxonomy", "show", "semantickitti", "dglss", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["source"] == "semantickitti" and data["target"] == "common10"
    assert data["classes"][0] == "background" and data["classes"][9] == "terrain" and len(data["classes"]) == 11
    assert len(data["map"]) == 34 and data["map"]["31"] == 0 and data["map"]["252"] == 1 and data["map"]["60"] == 7


def test_taxonomy_show_and_list_text() -> None:
    result = runner.invoke(app, ["taxonomy", "show", "nuscenes", "ns16"])
    assert result.exit_code == 0
    assert result.output.splitlines()[0] == "nuscenes -> ns16 (17 classes, 0 = ignore/background)"
    assert "vehicle.trailer" in result.output and " 9  trailer" in result.output
    assert "synlidar (33 ids) -> common10, sk19" in runner.invoke(app, ["taxonomy", "list"]).output


def _sk_dataset(root: Path, pred: Path) -> None:
    gt = [np.array([40, 40, 10, 10, 0]), np.array([72, 70, 252, 0])]
    pr = [np.array([40, 10, 10, 10, 40]), np.array([72, 0, 10, 99])]
    for i, (g, p) in enumerate(zip(gt, pr)):
        sk.write_points(root / f"sequences/08/velodyne/{i:06d}.bin", np.zeros((len(g), 4), dtype=np.float32))
        sk.write_labels(root / f"sequences/08/labels/{i:06d}.label", g, np.ones_like(g))
        sk.write_prediction(pred, "08", f"{i:06d}", p)


@pytest.mark.parametrize("rule,miou,acc,truck", [("semantickitti", 56.25, 500 / 7, 0.0),
                                                 ("nuscenes", 75.0, 500 / 6, None)])
def test_evaluate_semantickitti_json(tmp_path: Path, rule: str, miou: float, acc: float, truck) -> None:
    _sk_dataset(tmp_path / "sk", tmp_path / "pred")
    out = tmp_path / "scores.json"
    result = runner.invoke(app, ["evaluate", "--dataset", "semantickitti", "--root", str(tmp_path / "sk"),
                                 "--pred", str(tmp_path / "pred"), "--taxonomy", "common10", "--sequences", "08",
                                 "--rule", rule, "--json", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert set(data) >= {"classes", "iou", "miou", "acc", "confusion"}
    assert data["classes"][0] == "car" and len(data["classes"]) == 10
    # common10: gt (7,7,1,1) (9,10,1), pred (7,1,1,1) (9,0,1): car 3/4, drivable 1/2, terrain 1, vegetation 0
    assert data["iou"]["car"] == pytest.approx(75.0) and data["iou"]["drivable-surface"] == pytest.approx(50.0)
    assert data["iou"]["terrain"] == pytest.approx(100.0) and data["iou"]["vegetation"] == truck
    assert data["iou"]["truck"] is None
    assert data["miou"] == pytest.approx(miou) and data["acc"] == pytest.approx(acc, abs=1e-3)
    assert data["confusion"][10][0] == 1 and data["num_scans"] == 2 and data["units"] == ["08"]
    assert "mIoU" in result.output


def test_evaluate_rejects_count_mismatch(tmp_path: Path) -> None:
    _sk_dataset(tmp_path / "sk", tmp_path / "pred")
    sk.write_prediction(tmp_path / "pred", "08", "000001", np.array([72, 0, 10]))
    result = runner.invoke(app, ["evaluate", "--dataset", "semantickitti", "--root", str(tmp_path / "sk"),
                                 "--pred", str(tmp_path / "pred")])
    assert isinstance(result.exception, DataError)
    assert "000001.label: has 3 labels but the scan has 4 points" in str(result.exception)


def test_evaluate_missing_prediction(tmp_path: Path) -> None:
    _sk_dataset(tmp_path / "sk", tmp_path / "pred")
    (tmp_path / "pred/sequences/08/predictions/000000.label").unlink()
    result = runner.invoke(app, ["evaluate", "--dataset", "semantickitti", "--root", str(tmp_path / "sk"),
                                 "--pred", str(tmp_path / "pred")])
    assert "prediction missing for a labelled scan" in str(result.exception)


def test_evaluate_only_the_scans_asked_for(tmp_path: Path) -> None:
    """``only`` scores a subset (the scans of some prepared scenes) and needs no prediction for the rest."""
    from pc2d.datasets.evaluate import evaluate

    _sk_dataset(tmp_path / "sk", tmp_path / "pred")
    (tmp_path / "pred/sequences/08/predictions/000000.label").unlink()
    ev = evaluate("semantickitti", tmp_path / "sk", tmp_path / "pred", "common10", progress=False,
                  only=[("08", "000001")])
    assert ev.num_scans == 1
    assert ev.confusion.matrix.sum() == 3  # scan 000001's three labelled points, 000000 left out


def _ns_dataset(root: Path) -> None:
    labels = [np.array([17, 24, 30, 0], dtype=np.uint8), None, np.array([17, 17, 26], dtype=np.uint8)]
    sweeps = [nw.NuSweep(points=np.zeros((4 if lab is None else len(lab), 5), dtype=np.float32),
                         ego_to_world=np.eye(4), timestamp_us=1_000_000 + 250_000 * i, is_key_frame=lab is not None,
                         labels=lab) for i, lab in enumerate(labels)]
    nw.write_nuscenes(root, [nw.NuScene("scene-0103", "boston-seaport", np.eye(4), sweeps)])


def test_evaluate_nuscenes_json(tmp_path: Path) -> None:
    _ns_dataset(tmp_path / "ns")
    keys = [s for s in ns.NuScenesReader(tmp_path / "ns").sweeps("scene-0103") if s.is_key_frame]
    ns.write_lidarseg(tmp_path / "pred", keys[0].token, np.array([17, 24, 30, 17]))
    ns.write_lidarseg(tmp_path / "pred", keys[1].token, np.array([17, 23, 26]))  # one car as truck
    out = tmp_path / "scores.json"
    result = runner.invoke(app, ["evaluate", "--dataset", "nuscenes", "--root", str(tmp_path / "ns"),
                                 "--pred", str(tmp_path / "pred"), "--json", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    # car: tp 2 of gt 3, predicted 2 -> 2/3; truck: 0/1; drivable, sidewalk, vegetation: 1
    assert data["iou"]["car"] == pytest.approx(200 / 3) and data["iou"]["truck"] == 0.0
    assert data["iou"]["sidewalk"] == 100.0 and data["units"] == ["scene-0103"] and data["num_scans"] == 2
    assert data["miou"] == pytest.approx((200 / 3 + 0 + 300) / 5)
    ns.write_lidarseg(tmp_path / "pred", keys[1].token, np.array([17, 23]))
    result = runner.invoke(app, ["evaluate", "--dataset", "nuscenes", "--root", str(tmp_path / "ns"),
                                 "--pred", str(tmp_path / "pred")])
    assert "has 2 predictions but the sweep has 3 points" in str(result.exception)


def test_evaluate_unknown_ids(tmp_path: Path) -> None:
    _sk_dataset(tmp_path / "sk", tmp_path / "pred")
    sk.write_prediction(tmp_path / "pred", "08", "000001", np.array([72, 2, 10, 300]))
    args = ["evaluate", "--dataset", "semantickitti", "--root", str(tmp_path / "sk"), "--pred", str(tmp_path / "pred")]
    result = runner.invoke(app, args)
    assert "2 labels have ids unknown to semantickitti: 2, 300" in str(result.exception)
    result = runner.invoke(app, [*args, "--unknown-ids", "ignore", "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "s.json").read_text())["confusion"][10][0] == 1  # vegetation -> ignore
