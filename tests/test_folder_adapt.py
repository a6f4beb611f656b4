"""``pc2d adapt`` end to end on the tiny preset: the simulated world as a user's scan folder (no poses, intensity
0-255 or 0-1) becomes a fine-tuned model, every scan labelled in its own file type and a label-free report.
PLY runs by default (about 35 s); .bin, .pcd, .las and .laz with ``-m slow``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.datasets import folder
from pc2d.datasets import semantickitti as sk

FAST = ["models2d.overrides=[iterations=20,data.val_views=4]", "models3d.overrides=[epochs=1,finetune_iterations=4]",
        'fusion.overrides=["counts={car: 2, conic: 2, top: 1, bottom: 1}"]']


def labels_back(path: Path) -> np.ndarray:
    """The labels of a written-back file, read with the file type's own library."""
    if path.suffix == ".label":
        return np.fromfile(path, dtype=np.uint32)
    if path.suffix == ".ply":
        from plyfile import PlyData

        return np.asarray(PlyData.read(str(path))["vertex"]["label"])
    if path.suffix == ".pcd":
        from pypcd4 import PointCloud

        return np.asarray(PointCloud.from_path(path).pc_data["label"])
    import laspy

    return np.asarray(laspy.read(path).classification)


# (file type, intensity scale): the PLY run is the default test, the other types the slow ones
TYPES = [(".ply", 255.0), *(pytest.param(t, s, marks=pytest.mark.slow) for t, s in
                            [(".bin", 1.0), (".pcd", 255.0), (".las", 255.0), (".laz", 255.0)])]


@pytest.mark.parametrize("suffix,scale", TYPES)
def test_adapt_labels_every_scan_in_its_own_format(sk_tiny: Path, tmp_path: Path, suffix: str, scale: float) -> None:
    src, rec = sk.Sequence(sk_tiny, "00"), tmp_path / "my_drive"
    sizes = []
    for i in range(src.num_scans):
        pts = src.points(i)
        pts[:, 3] = np.round(pts[:, 3] * 255) if scale == 255 else pts[:, 3]
        folder.write_scan(rec / f"frame{i}{suffix}", pts)
        sizes.append(len(pts))
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["adapt", "--target", str(rec), "--out", str(out), "--preset", "tiny", *FAST])
    assert result.exit_code == 0, result.output
    assert len(sk.read_poses(rec / "poses.txt")) == src.num_scans  # estimated by KISS-ICP on the way
    labelled = out / "predict" / "labelled"
    for i, n in enumerate(sizes):
        labels = labels_back(labelled / (f"frame{i}.label" if suffix == ".bin" else f"frame{i}{suffix}"))
        assert len(labels) == n and 1 <= labels.min() and labels.max() <= 10
    assert (labelled / "classes.txt").read_text().splitlines()[1] == "1 car"
    report = json.loads((out / "adapt_report" / "report.json").read_text())
    assert abs(sum(report["class_shares"].values()) - 1.0) < 1e-6
    assert 0.0 < report["seen_share"] <= 1.0 and sum(report["confidence_histogram"]["counts"]) > 0
    for name in [*report["pictures"], "confidence.png", "report.md"]:
        assert (out / "adapt_report" / name).stat().st_size > 500, name
    scene = json.loads(next((out / "prepare" / "target").glob("*/meta.json")).read_text())
    assert abs(scene["sensor_height"] - 1.73) < 0.05 and scene["intensity_range"] == scale


def test_adapt_config_with_a_real_source(tmp_path: Path) -> None:
    from pc2d.pipeline.adapt import adapt_config

    cfg = adapt_config("demo", tmp_path / "scans", "semantickitti", "/data/semantickitti", intensity_range=255)
    assert (cfg.source.dataset, cfg.source.root, cfg.source.train_split) == ("semantickitti", "/data/semantickitti",
                                                                              "train")
    assert cfg.target.dataset == "folder" and cfg.target.root == str((tmp_path / "scans").resolve())
    assert cfg.methods == ["finetuned"] and "intensity_range=255" in cfg.prepare.overrides
