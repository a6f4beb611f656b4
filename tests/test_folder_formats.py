"""Scan folders (pc2d.datasets.folder): every file type read back exactly, labels written back, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pc2d.datasets import folder
from pc2d.datasets import semantickitti as sk
from pc2d.errors import DataError

# (suffix, text encoding, intensity scale written): LAS stores intensity as uint16, so only 0-255 there
CASES = [(".bin", False, 1.0), (".bin", False, 255.0), (".pcd", True, 1.0), (".pcd", False, 255.0),
         (".ply", True, 255.0), (".ply", False, 1.0), (".las", False, 255.0), (".laz", False, 255.0)]


def world_scans(root: Path, count: int = 3) -> list[np.ndarray]:
    """The first scans of the tiny simulated SemanticKITTI world (a few thousand points each)."""
    seq = sk.Sequence(root, "00")
    return [seq.points(i)[::8] for i in range(count)]


def write_folder(scans: list[np.ndarray], out: Path, suffix: str, text: bool, scale: float) -> list[np.ndarray]:
    """Write the scans as ``scan_<i><suffix>`` with intensity rescaled to 0-scale; returns what was written."""
    written = []
    for i, pts in enumerate(scans):
        pts = pts.copy()
        pts[:, 3] = np.round(pts[:, 3] * 255) if scale == 255 else pts[:, 3]
        folder.write_scan(out / f"scan_{i}{suffix}", pts, text=text)
        written.append(pts)
    return written


@pytest.mark.parametrize("suffix,text,scale", CASES)
def test_every_type_reads_back(sk_tiny: Path, tmp_path: Path, suffix: str, text: bool, scale: float) -> None:
    written = write_folder(world_scans(sk_tiny), tmp_path / "rec", suffix, text, scale)
    seq = folder.Sequence(tmp_path / "rec")
    assert seq.seq == "rec" and seq.frames == ["scan_0", "scan_1", "scan_2"]
    assert seq.intensity_range == scale
    # LAS: integer coordinates of 0.1 mm (half a step + float32 rounding); ASCII PCD: pypcd4 writes 10 decimals (4e-15 comes back as 0)
    atol = 6e-5 if suffix in (".las", ".laz") else 1e-10 if (suffix, text) == (".pcd", True) else 0.0
    for i, pts in enumerate(written):
        got = seq.points(i)
        np.testing.assert_allclose(got[:, :3], pts[:, :3], rtol=0, atol=atol)
        np.testing.assert_allclose(got[:, 3], pts[:, 3] / np.float32(scale), rtol=0, atol=atol)


def test_intensity_range_override_and_natural_order(sk_tiny: Path, tmp_path: Path) -> None:
    scans = world_scans(sk_tiny, 1) * 11
    write_folder(scans, tmp_path / "rec", ".bin", False, 255.0)
    seq = folder.Sequence(tmp_path / "rec", intensity_range=1000.0)
    assert seq.frames[:3] == ["scan_0", "scan_1", "scan_2"] and seq.frames[-1] == "scan_10"
    assert seq.points(0)[:, 3].max() <= 0.255


@pytest.mark.parametrize("suffix,text", [(".bin", False), (".pcd", True), (".pcd", False), (".ply", False),
                                         (".las", False), (".laz", False)])
def test_labels_written_back_open_in_their_library(sk_tiny: Path, tmp_path: Path, suffix: str, text: bool) -> None:
    pts = write_folder(world_scans(sk_tiny, 1), tmp_path / "rec", suffix, text, 255.0)[0]
    labels = np.arange(len(pts)) % 11
    out = folder.write_labelled(tmp_path / "rec" / f"scan_0{suffix}", labels, tmp_path / "pred")
    if suffix == ".bin":
        got = np.fromfile(out, dtype=np.uint32)
    elif suffix == ".pcd":
        from pypcd4 import PointCloud

        pc = PointCloud.from_path(out)
        got = pc.pc_data["label"]
        np.testing.assert_allclose(pc.pc_data["x"], pts[:, 0], rtol=0, atol=1e-10)  # ASCII: 10 decimals
    elif suffix == ".ply":
        from plyfile import PlyData

        vertex = PlyData.read(str(out))["vertex"]
        got = vertex["label"]
        np.testing.assert_array_equal(vertex["intensity"], pts[:, 3])
    else:
        import laspy

        las = laspy.read(out)
        got = np.asarray(las.classification)
        np.testing.assert_array_equal(np.asarray(las.intensity), pts[:, 3])
    np.testing.assert_array_equal(got, labels)


def test_mixed_types_name_a_file(sk_tiny: Path, tmp_path: Path) -> None:
    scans = world_scans(sk_tiny, 2)
    folder.write_scan(tmp_path / "rec" / "a.bin", scans[0])
    folder.write_scan(tmp_path / "rec" / "b.ply", scans[1])
    with pytest.raises(DataError, match="mixes scan types") as e:
        folder.Sequence(tmp_path / "rec")
    assert e.value.path == tmp_path / "rec" / "b.ply"


@pytest.mark.parametrize("suffix", [".pcd", ".ply", ".las", ".bin"])
def test_unreadable_file_names_it(tmp_path: Path, suffix: str) -> None:
    bad = tmp_path / "rec" / f"broken{suffix}"
    bad.parent.mkdir()
    bad.write_bytes(b"not a point cloud at all")
    seq = folder.Sequence(tmp_path / "rec", intensity_range=1.0)
    with pytest.raises(DataError) as e:
        seq.points(0)
    assert e.value.path == bad


def test_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "rec").mkdir()
    with pytest.raises(DataError, match="no scan files"):
        folder.Sequence(tmp_path / "rec")


def test_poses_kitti_and_tum_and_wrong_length(sk_tiny: Path, tmp_path: Path) -> None:
    from scipy.spatial.transform import Rotation

    write_folder(world_scans(sk_tiny), tmp_path / "rec", ".bin", False, 1.0)
    poses = sk.Sequence(sk_tiny, "00").lidar_poses[:3]
    sk.write_poses(tmp_path / "rec" / "poses.txt", poses)
    np.testing.assert_allclose(folder.Sequence(tmp_path / "rec").lidar_poses, poses, atol=1e-9)
    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    rows = [f"{0.1 * i} {' '.join(map(repr, p[:3, 3]))} {' '.join(map(repr, q))}" for i, (p, q) in
            enumerate(zip(poses, quat))]
    (tmp_path / "rec" / "poses.txt").write_text("\n".join(rows) + "\n")
    np.testing.assert_allclose(folder.Sequence(tmp_path / "rec").lidar_poses, poses, atol=1e-9)
    sk.write_poses(tmp_path / "rec" / "poses.txt", poses[:2])
    with pytest.raises(DataError, match="2 poses for 3 scans") as e:
        _ = folder.Sequence(tmp_path / "rec").lidar_poses
    assert e.value.path == tmp_path / "rec" / "poses.txt"


def test_georeferenced_scan_is_refused(sk_tiny: Path, tmp_path: Path) -> None:
    pts = world_scans(sk_tiny, 1)[0].astype(np.float64)
    pts[:, 0] += 500000.0  # UTM easting: float32 would keep half a metre
    folder.write_scan(tmp_path / "rec" / "utm.las", pts)
    with pytest.raises(DataError, match="sensor frame"):
        folder.Sequence(tmp_path / "rec", intensity_range=1.0).points(0)


def test_constant_las_gps_time_is_no_timestamp(sk_tiny: Path, tmp_path: Path) -> None:
    write_folder(world_scans(sk_tiny, 1), tmp_path / "rec", ".las", False, 255.0)  # point format 6: gps_time = 0
    assert folder.Sequence(tmp_path / "rec").points_and_times(0)[1] is None  # deskewing on zeros aborts KISS-ICP
