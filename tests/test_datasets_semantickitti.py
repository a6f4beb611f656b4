"""SemanticKITTI / SynLiDAR format: round trips, the pose chain, splits and every bad input's clear error."""

from pathlib import Path

import numpy as np
import pytest

from pc2d.datasets import semantickitti as sk
from pc2d.datasets import synlidar
from pc2d.datasets.splits import get_split, splits
from pc2d.errors import ConfigError, DataError

# KITTI's LiDAR -> camera axes: x_cam = -y_lidar, y_cam = -z_lidar, z_cam = x_lidar, plus an offset
TR = np.array([[0.0, -1, 0, 0.0], [0, 0, -1, -0.08], [1, 0, 0, -0.27], [0, 0, 0, 1]])


def _translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = [x, y, z]
    return m


def _write_sequence(root: Path, seq: str = "00", n: int = 2, calib: bool = True) -> list[np.ndarray]:
    d = root / "sequences" / seq
    scans = [np.arange(4 * (3 + i), dtype=np.float32).reshape(-1, 4) for i in range(n)]
    for i, pts in enumerate(scans):
        sk.write_points(d / "velodyne" / f"{i:06d}.bin", pts)
        sk.write_labels(d / "labels" / f"{i:06d}.label", np.full(len(pts), 40), np.arange(len(pts)))
    sk.write_poses(d / "poses.txt", np.stack([_translation(0, 0, 2.0 * i) for i in range(n)]))
    if calib:
        sk.write_calib(d / "calib.txt", {"P0": np.eye(4)[:3], "Tr": TR})
    sk.write_times(d / "times.txt", np.arange(n) * 0.1)
    return scans


def test_points_and_labels_round_trip(tmp_path: Path) -> None:
    pts = np.array([[1.5, -2.0, 0.25, 0.5], [3.0, 4.0, -1.0, 0.0]], dtype=np.float32)
    sk.write_points(tmp_path / "a.bin", pts)
    assert (tmp_path / "a.bin").stat().st_size == 32
    np.testing.assert_array_equal(sk.read_points(tmp_path / "a.bin"), pts)
    sk.write_labels(tmp_path / "a.label", np.array([40, 252]), np.array([0, 7]))
    raw = sk.read_labels(tmp_path / "a.label", num_points=2)
    assert raw.dtype == np.uint32 and raw.tolist() == [40, (7 << 16) | 252]
    assert (raw & 0xFFFF).tolist() == [40, 252] and (raw >> 16).tolist() == [0, 7]


def test_poses_calib_times_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    poses = np.tile(np.eye(4), (3, 1, 1))
    rotations = np.linalg.qr(rng.normal(size=(3, 3, 3)))[0]  # poses are rigid: the reader checks it
    poses[:, :3, :3] = rotations * np.sign(np.linalg.det(rotations))[:, None, None]
    poses[:, :3, 3] = rng.normal(size=(3, 3))
    sk.write_poses(tmp_path / "poses.txt", poses)
    np.testing.assert_allclose(sk.read_poses(tmp_path / "poses.txt"), poses, rtol=1e-12)
    calib = {"P2": rng.normal(size=(3, 4)), "Tr": TR}
    sk.write_calib(tmp_path / "calib.txt", calib)
    back = sk.read_calib(tmp_path / "calib.txt")
    assert list(back) == ["P2", "Tr"]
    np.testing.assert_allclose(back["P2"][:3], calib["P2"], rtol=1e-12)
    np.testing.assert_allclose(back["P2"][3], [0, 0, 0, 1])
    sk.write_times(tmp_path / "times.txt", np.array([0.0, 0.103, 0.2]))
    np.testing.assert_allclose(sk.read_times(tmp_path / "times.txt"), [0.0, 0.103, 0.2])


def test_image_labels_round_trip(tmp_path: Path) -> None:
    small = np.array([[0, 10], [81, 255]])
    sk.write_image_labels(tmp_path / "a.png", small)
    np.testing.assert_array_equal(sk.read_image_labels(tmp_path / "a.png"), small)
    wide = np.array([[0, 259], [10, 40]])  # moving-* ids need uint16
    sk.write_image_labels(tmp_path / "b.png", wide)
    np.testing.assert_array_equal(sk.read_image_labels(tmp_path / "b.png"), wide)


def test_pose_chain_by_hand() -> None:
    # the camera moves 2 m along its optical axis = 2 m along the LiDAR's x axis
    lidar = sk.camera_to_lidar_poses(_translation(0, 0, 2.0)[None], TR)
    np.testing.assert_allclose(lidar[0], _translation(2.0, 0, 0), atol=1e-12)
    np.testing.assert_allclose(sk.lidar_to_camera_poses(lidar, TR)[0], _translation(0, 0, 2.0), atol=1e-12)


def test_sequence(tmp_path: Path) -> None:
    scans = _write_sequence(tmp_path)
    seq = sk.Sequence(tmp_path, "00")
    assert seq.frames == ["000000", "000001"] and seq.num_scans == 2
    np.testing.assert_array_equal(seq.points(1), scans[1])
    assert seq.labels(1).tolist() == [40] * 4  # instance bits dropped
    np.testing.assert_allclose(seq.lidar_poses[1], _translation(2.0, 0, 0), atol=1e-12)
    np.testing.assert_allclose(seq.times(), [0.0, 0.1])
    assert seq.image_path(1) == tmp_path / "sequences/00/image_2/000001.png"
    assert seq.prediction_path(1, tmp_path / "pred") == tmp_path / "pred/sequences/00/predictions/000001.label"
    (tmp_path / "sequences/00/labels/000001.label").unlink()
    assert seq.labels(1) is None  # an unlabelled (test) scan
    assert sk.sequence_names(tmp_path) == ["00"]


def test_synlidar_poses_are_used_as_they_are(tmp_path: Path) -> None:
    _write_sequence(tmp_path, calib=False)
    seq = synlidar.Sequence(tmp_path, "00")
    np.testing.assert_allclose(seq.lidar_poses[1], _translation(0, 0, 2.0))


def test_prediction_writer(tmp_path: Path) -> None:
    path = sk.write_prediction(tmp_path, "08", "000003", np.array([10, 40, 0]))
    assert path == tmp_path / "sequences/08/predictions/000003.label"
    assert np.fromfile(path, dtype=np.uint32).tolist() == [10, 40, 0]


def test_bad_bin_size(tmp_path: Path) -> None:
    (tmp_path / "x.bin").write_bytes(b"\0" * 20)
    with pytest.raises(DataError, match=r"x\.bin: size 20 bytes is not a multiple of 16"):
        sk.read_points(tmp_path / "x.bin")


def test_nan_coordinates(tmp_path: Path) -> None:
    pts = np.zeros((3, 4), dtype=np.float32)
    pts[2, 1] = np.nan
    pts[1, 0] = np.inf
    sk.write_points(tmp_path / "x.bin", pts)
    with pytest.raises(DataError, match=r"x\.bin: 2 points have NaN/inf coordinates \(first at index 1\)"):
        sk.read_points(tmp_path / "x.bin")


def test_label_count_mismatch(tmp_path: Path) -> None:
    _write_sequence(tmp_path)
    sk.write_labels(tmp_path / "sequences/00/labels/000000.label", np.zeros(5))
    with pytest.raises(DataError, match=r"000000\.label: has 5 labels but the scan has 3 points"):
        sk.Sequence(tmp_path, "00").labels(0)


def test_missing_and_short_poses(tmp_path: Path) -> None:
    _write_sequence(tmp_path)
    poses = tmp_path / "sequences/00/poses.txt"
    poses.write_text(poses.read_text().splitlines()[0] + "\n")
    with pytest.raises(DataError, match=r"poses\.txt: has 1 poses but the sequence has 2 scans"):
        _ = sk.Sequence(tmp_path, "00").lidar_poses
    poses.write_text("1 0 0 0 0 1 0 0\n")
    with pytest.raises(DataError, match=r"poses\.txt: line 1: 8 values, a pose row needs 12"):
        _ = sk.Sequence(tmp_path, "00").lidar_poses
    poses.unlink()
    with pytest.raises(DataError, match=r"poses\.txt: poses file not found"):
        _ = sk.Sequence(tmp_path, "00").lidar_poses


def test_missing_calib_or_tr(tmp_path: Path) -> None:
    _write_sequence(tmp_path)
    calib = tmp_path / "sequences/00/calib.txt"
    calib.write_text(calib.read_text().splitlines()[0] + "\n")
    with pytest.raises(DataError, match=r"calib\.txt: no 'Tr' row"):
        _ = sk.Sequence(tmp_path, "00").lidar_poses
    calib.unlink()
    with pytest.raises(DataError, match=r"calib\.txt: calibration file not found"):
        _ = sk.Sequence(tmp_path, "00").lidar_poses


def test_missing_scan_folder(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not a dataset root"):
        sk.sequence_names(tmp_path)
    (tmp_path / "sequences/00").mkdir(parents=True)
    with pytest.raises(DataError, match=r"08: sequence not found \(the dataset has: 00\)"):
        sk.Sequence(tmp_path, "08")
    with pytest.raises(DataError, match="sequence has no velodyne folder"):
        sk.Sequence(tmp_path, "00")


def test_splits() -> None:
    assert get_split("semantickitti", "train") == ["00", "01", "02", "03", "04", "05", "06", "07", "09"]
    assert get_split("semantickitti", "val") == ["10"] and get_split("semantickitti", "test") == ["08"]
    assert get_split("synlidar", "val") == ["05", "10"] and len(get_split("synlidar", "train")) == 11
    ns = splits("nuscenes")
    assert len(ns["train"]) == 630 and len(ns["val"]) == 70 and len(ns["test"]) == 150
    assert ns["train"][-1] == "scene-1006" and ns["val"][0] == "scene-1007" and ns["val"][-1] == "scene-1110"
    assert ns["test"] == ns["official_val"] and not set(ns["train"]) & set(ns["test"])
    with pytest.raises(ConfigError, match="unknown semantickitti split 'dev'"):
        get_split("semantickitti", "dev")
