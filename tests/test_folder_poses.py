"""KISS-ICP poses of scan folders against the simulated world's true poses; ``pc2d prepare`` fills them in and
measures the sensor height."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.datasets import folder
from pc2d.datasets import semantickitti as sk
from pc2d.datasets.odometry import drift, ensure_poses, estimate_poses, registered_share
from pc2d.errors import DataError
from pc2d.scenes.geometry import relative_poses

# On a 30-scan sequence of the demo world's HDL-64 (1024 azimuth steps, about 25 m) KISS-ICP with the ground
# left out of registration measured 0.65 % and 1.2 deg/100 m, 0.10 m off after 25 m; the bounds leave room.
MAX_TRANSLATION_PCT = 1.5
MAX_ROTATION_DEG_PER_100M = 2.0
MAX_END_ERROR_M = 0.25


@pytest.fixture(scope="module")
def demo_sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 scans of the demo world's SemanticKITTI sequence 00, without camera images."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    cfg = load_sim_config("semantickitti", "demo", ['sequences=["00"]', "num_scans=30", "camera.enabled=false"])
    return simulate(cfg, tmp_path_factory.mktemp("sk_demo30"), progress=False)


def test_kiss_icp_within_tolerance_of_true_poses(demo_sequence: Path) -> None:
    seq = folder.Sequence(demo_sequence / "sequences" / "00" / "velodyne")
    true = relative_poses(sk.Sequence(demo_sequence, "00").lidar_poses)
    est = estimate_poses(seq, progress=False)
    np.testing.assert_allclose(est[0], np.eye(4), atol=1e-9)
    err = drift(est, true)
    assert err["translation_pct"] < MAX_TRANSLATION_PCT, err
    assert err["rotation_deg_per_100m"] < MAX_ROTATION_DEG_PER_100M, err
    assert np.linalg.norm(est[-1, :3, 3] - true[-1, :3, 3]) < MAX_END_ERROR_M
    assert registered_share(seq, est, true) > 0.2


def test_prepare_estimates_missing_poses_and_sensor_height(sk_tiny: Path, tmp_path: Path) -> None:
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    src = sk.Sequence(sk_tiny, "00")
    rec = tmp_path / "drive"
    for i in range(src.num_scans):
        folder.write_scan(rec / f"{i}.pcd", src.points(i))
    cfg = load_config(PrepareConfig, ["tiny", {"dataset": "folder", "root": str(rec), "out": str(tmp_path / "sc")}],
                      [], group="scenes")
    scenes = prepare_dataset(cfg, progress=False)
    assert (rec / "poses.txt").exists() and len(sk.read_poses(rec / "poses.txt")) == src.num_scans
    meta = json.loads((scenes[0] / "meta.json").read_text())
    assert meta["dataset"] == "folder" and meta["sequence"] == "drive" and meta["scans"][:2] == ["0", "1"]
    assert abs(meta["sensor_height"] - 1.73) < 0.05  # the simulated HDL-64 is mounted 1.73 m high


def test_poses_command_writes_and_keeps(sk_tiny: Path, tmp_path: Path) -> None:
    src = sk.Sequence(sk_tiny, "00")
    for i in range(4):
        folder.write_scan(tmp_path / "rec" / f"{i:03d}.bin", src.points(i))
    runner = CliRunner()
    result = runner.invoke(app, ["poses", "--dataset", "folder", "--root", str(tmp_path / "rec")])
    assert result.exit_code == 0, result.output
    assert len(sk.read_poses(tmp_path / "rec" / "poses.txt")) == 4
    assert "exists" in runner.invoke(app, ["poses", "--root", str(tmp_path / "rec")]).output


def write_ply_with_times(path: Path, pts: np.ndarray) -> np.ndarray:
    """A PLY scan with a per-point ``t`` column (the azimuth's share of the revolution, as a spinning LiDAR)."""
    from plyfile import PlyData, PlyElement

    t = (np.arctan2(pts[:, 1], pts[:, 0]) + np.pi) / (2 * np.pi) * 0.1
    vertex = np.empty(len(pts), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4"), ("t", "f8")])
    for j, c in enumerate(("x", "y", "z", "intensity")):
        vertex[c] = pts[:, j]
    vertex["t"] = t
    path.parent.mkdir(parents=True, exist_ok=True)
    PlyData([PlyElement.describe(vertex, "vertex")]).write(str(path))
    return t


def test_per_point_timestamps_are_read_and_deskew(sk_tiny: Path, tmp_path: Path) -> None:
    src = sk.Sequence(sk_tiny, "00")
    times = [write_ply_with_times(tmp_path / "rec" / f"{i}.ply", src.points(i)) for i in range(6)]
    seq = folder.Sequence(tmp_path / "rec")
    np.testing.assert_array_equal(seq.points_and_times(3)[1], times[3])
    est = estimate_poses(seq, progress=False)  # deskewed: runs, stays near the true path
    true = relative_poses(src.lidar_poses[:6])
    assert np.linalg.norm(est[-1, :3, 3] - true[-1, :3, 3]) < 0.5
    folder.write_scan(tmp_path / "rec" / "6.ply", src.points(6))  # no time column
    with pytest.raises(DataError, match="no per-point timestamps"):
        estimate_poses(folder.Sequence(tmp_path / "rec"), progress=False)


def test_read_only_folder_says_so(sk_tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(path: Path, poses: np.ndarray) -> None:  # what a read-only folder does (the tests run as root)
        raise PermissionError(13, "Permission denied", str(path))

    src = sk.Sequence(sk_tiny, "00")
    for i in range(3):
        folder.write_scan(tmp_path / "rec" / f"{i}.bin", src.points(i))
    monkeypatch.setattr(sk, "write_poses", refuse)
    with pytest.raises(DataError, match="cannot be written .Permission denied.") as e:
        ensure_poses(folder.Sequence(tmp_path / "rec"), progress=False)
    assert e.value.path == tmp_path / "rec" / "poses.txt"


def test_a_labels_folder_beside_the_scans_is_ignored(sk_tiny: Path, tmp_path: Path) -> None:
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    src = sk.Sequence(sk_tiny, "00")
    for i in range(4):
        folder.write_scan(tmp_path / "rec" / f"{i}.bin", src.points(i))
    (tmp_path / "rec" / "labels").mkdir()  # e.g. the user's own annotation attempts
    sk.write_poses(tmp_path / "rec" / "poses.txt", src.lidar_poses[:4])
    cfg = load_config(PrepareConfig, ["tiny", {"dataset": "folder", "root": str(tmp_path / "rec"),
                                               "out": str(tmp_path / "sc")}], [], group="scenes")
    assert len(prepare_dataset(cfg, progress=False)) == 1
