"""A half-broken dataset copy: every bad file is one clear error naming it, before any scene is written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from faultkit import assert_refused, prepare_args, run_pc2d, snapshot

SEQ = Path("sequences/00")


def replace_line(path: Path, n: int, text: str) -> None:
    """Replace line ``n`` (1-based) of a text file."""
    lines = path.read_text().splitlines()
    lines[n - 1] = text
    path.write_text("\n".join(lines) + "\n")


def set_value(path: Path, n: int, column: int, value: str) -> None:
    """Put ``value`` in column ``column`` of line ``n`` of a whitespace-separated text file."""
    values = path.read_text().splitlines()[n - 1].split()
    values[column] = value
    replace_line(path, n, " ".join(values))


def scan(root: Path, i: int) -> Path:
    return root / SEQ / "velodyne" / f"{i:06d}.bin"


def label(root: Path, i: int) -> Path:
    return root / SEQ / "labels" / f"{i:06d}.label"


def refused_prepare(root: Path, tmp_path: Path, *names: object, dataset: str = "semantickitti") -> None:
    """``pc2d prepare`` fails with a message naming ``names`` and leaves no output folder behind."""
    out = tmp_path / "out"
    assert_refused(run_pc2d(*prepare_args(root, out, dataset=dataset)), *names)
    assert snapshot(out) == {} and not out.exists()


def test_nan_in_poses_names_the_file_and_line(sk_root: Path, tmp_path: Path) -> None:
    set_value(sk_root / SEQ / "poses.txt", 3, 3, "nan")
    refused_prepare(sk_root, tmp_path, "poses.txt", "line 3", "NaN")


def test_inf_in_calib_names_the_file_and_line(sk_root: Path, tmp_path: Path) -> None:
    calib = sk_root / SEQ / "calib.txt"
    n = next(i for i, line in enumerate(calib.read_text().splitlines(), 1) if line.startswith("Tr:"))
    set_value(calib, n, 4, "inf")
    refused_prepare(sk_root, tmp_path, "calib.txt", f"line {n}")


def test_short_pose_row_names_the_line(sk_root: Path, tmp_path: Path) -> None:
    poses = sk_root / SEQ / "poses.txt"
    replace_line(poses, 5, " ".join(poses.read_text().splitlines()[4].split()[:11]))
    refused_prepare(sk_root, tmp_path, "poses.txt", "line 5", "11 values")


def test_text_in_poses_names_the_line(sk_root: Path, tmp_path: Path) -> None:
    set_value(sk_root / SEQ / "poses.txt", 2, 0, "abc")
    refused_prepare(sk_root, tmp_path, "poses.txt", "line 2")


def test_fewer_poses_than_scans(sk_root: Path, tmp_path: Path) -> None:
    poses = sk_root / SEQ / "poses.txt"
    poses.write_text("\n".join(poses.read_text().splitlines()[:10]) + "\n")
    refused_prepare(sk_root, tmp_path, "poses.txt", "10 poses", "12 scans")


def test_calib_without_tr(sk_root: Path, tmp_path: Path) -> None:
    calib = sk_root / SEQ / "calib.txt"
    calib.write_text("".join(line + "\n" for line in calib.read_text().splitlines() if not line.startswith("Tr:")))
    refused_prepare(sk_root, tmp_path, "calib.txt", "Tr")


def test_missing_poses_file(sk_root: Path, tmp_path: Path) -> None:
    (sk_root / SEQ / "poses.txt").unlink()
    refused_prepare(sk_root, tmp_path, "poses.txt", "not found")


def test_nan_intensity_names_the_scan(sk_root: Path, tmp_path: Path) -> None:
    pts = np.fromfile(scan(sk_root, 2), np.float32).reshape(-1, 4)
    pts[7, 3] = np.nan
    pts.tofile(scan(sk_root, 2))
    refused_prepare(sk_root, tmp_path, "000002.bin", "intensity", "index 7")


def test_inf_coordinate_names_the_scan(sk_root: Path, tmp_path: Path) -> None:
    pts = np.fromfile(scan(sk_root, 3), np.float32).reshape(-1, 4)
    pts[0, 1] = np.inf
    pts.tofile(scan(sk_root, 3))
    refused_prepare(sk_root, tmp_path, "000003.bin", "coordinates")


def test_truncated_bin_is_blamed_on_the_bin_not_the_label(sk_root: Path, tmp_path: Path) -> None:
    path = scan(sk_root, 11)
    path.write_bytes(path.read_bytes()[:-3])
    out = tmp_path / "out"
    run = run_pc2d(*prepare_args(sk_root, out))
    assert_refused(run, "000011.bin", "not a multiple of 16")
    assert ".label" not in run.output and not out.exists()


def test_label_count_differs_from_the_scan(sk_root: Path, tmp_path: Path) -> None:
    path = label(sk_root, 9)
    path.write_bytes(path.read_bytes()[:-8])
    refused_prepare(sk_root, tmp_path, "000009.label", "labels but the scan has")


def test_label_size_not_a_multiple_of_4(sk_root: Path, tmp_path: Path) -> None:
    path = label(sk_root, 4)
    path.write_bytes(path.read_bytes()[:-1])
    refused_prepare(sk_root, tmp_path, "000004.label", "multiple of 4")


def test_unknown_raw_label_id_is_refused_at_prepare(sk_root: Path, tmp_path: Path) -> None:
    ids = np.fromfile(label(sk_root, 3), np.uint32)
    ids[:5] = 999
    ids.tofile(label(sk_root, 3))
    refused_prepare(sk_root, tmp_path, "000003.label", "999", "semantickitti class system")


def test_missing_label_of_one_scan(sk_root: Path, tmp_path: Path) -> None:
    label(sk_root, 10).unlink()  # in the last scene: found before the first is written
    refused_prepare(sk_root, tmp_path, "000010.label", "missing")


def test_missing_scan_in_the_middle(sk_root: Path, tmp_path: Path) -> None:
    scan(sk_root, 4).unlink()
    refused_prepare(sk_root, tmp_path, "000004.bin", "consecutive")


def test_root_without_sequences(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    refused_prepare(tmp_path / "empty", tmp_path, "empty/sequences")


def test_stray_files_in_velodyne_are_ignored_with_a_warning(sk_root: Path, tmp_path: Path) -> None:
    (sk_root / SEQ / "velodyne" / "README.txt").write_text("notes")
    (sk_root / SEQ / "velodyne" / "000003.bin.bak").write_bytes(b"\0" * 7)
    (sk_root / SEQ / "velodyne" / "._000004.bin").write_bytes(b"\0" * 5)  # macOS resource fork: hidden, skipped
    run = run_pc2d(*prepare_args(sk_root, tmp_path / "out"))
    assert run.code == 0 and "Traceback" not in run.output, run.output
    assert "warning" in run.output and "README.txt" in run.output and "000003.bin.bak" in run.output
    assert "3 scene(s)" in run.output


def test_all_scans_empty_is_a_clear_error(sk_root: Path, tmp_path: Path) -> None:
    for i in range(12):
        scan(sk_root, i).write_bytes(b"")
        label(sk_root, i).write_bytes(b"")
    refused_prepare(sk_root, tmp_path, "no scene with points")


def test_one_empty_scene_is_skipped_with_a_count(sk_root: Path, tmp_path: Path) -> None:
    for i in range(4, 8):  # the second scene of four scans
        scan(sk_root, i).write_bytes(b"")
        label(sk_root, i).write_bytes(b"")
    out = tmp_path / "out"
    run = run_pc2d(*prepare_args(sk_root, out))
    assert run.code == 0 and "Traceback" not in run.output, run.output
    assert "00_000004_000007 skipped" in run.output and "1 of 3 scene(s) skipped" in run.output
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "00_000000_000003", "00_000008_000011", "prepare.json"]


def test_synlidar_nan_pose(sl_root: Path, tmp_path: Path) -> None:
    set_value(sl_root / SEQ / "poses.txt", 4, 11, "nan")
    refused_prepare(sl_root, tmp_path, "poses.txt", "line 4", dataset="synlidar")


def test_nuscenes_nan_ego_pose_names_the_table(ns_root: Path, tmp_path: Path) -> None:
    table = ns_root / "v1.0-mini" / "ego_pose.json"
    rows = json.loads(table.read_text())
    rows[2]["translation"][0] = float("nan")
    table.write_text(json.dumps(rows))
    refused_prepare(ns_root, tmp_path, "ego_pose.json", rows[2]["token"], dataset="nuscenes")


def test_nuscenes_truncated_sweep_names_the_sweep(ns_root: Path, tmp_path: Path) -> None:
    sweep = sorted((ns_root / "sweeps" / "LIDAR_TOP").glob("*.pcd.bin"))[0]
    sweep.write_bytes(sweep.read_bytes()[:-4])
    refused_prepare(ns_root, tmp_path, sweep.name, "multiple of 20", dataset="nuscenes")


def test_nuscenes_lidarseg_count_differs(ns_root: Path, tmp_path: Path) -> None:
    path = sorted((ns_root / "lidarseg" / "v1.0-mini").glob("*_lidarseg.bin"))[0]
    path.write_bytes(path.read_bytes()[:-2])
    refused_prepare(ns_root, tmp_path, path.name, "labels but the sweep has", dataset="nuscenes")


def test_nuscenes_without_lidarseg(ns_root: Path, tmp_path: Path) -> None:
    (ns_root / "v1.0-mini" / "lidarseg.json").unlink()
    refused_prepare(ns_root, tmp_path, "v1.0-mini", "lidarseg", dataset="nuscenes")


@pytest.mark.parametrize("column", [3, 7])
def test_nuscenes_nan_calibration(ns_root: Path, tmp_path: Path, column: int) -> None:
    table = ns_root / "v1.0-mini" / "calibrated_sensor.json"
    rows = json.loads(table.read_text())
    values = rows[0]["translation"] + rows[0]["rotation"]
    values[column - 1] = float("nan")
    rows[0]["translation"], rows[0]["rotation"] = values[:3], values[3:]
    table.write_text(json.dumps(rows))
    refused_prepare(ns_root, tmp_path, "calibrated_sensor.json", dataset="nuscenes")


def test_pose_that_is_not_rigid(sk_root: Path, tmp_path: Path) -> None:
    replace_line(sk_root / SEQ / "poses.txt", 6, " ".join(["0"] * 12))
    refused_prepare(sk_root, tmp_path, "poses.txt", "line 6", "not a rotation")


def test_calib_tr_that_is_not_rigid(sk_root: Path, tmp_path: Path) -> None:
    calib = sk_root / SEQ / "calib.txt"
    n = next(i for i, line in enumerate(calib.read_text().splitlines(), 1) if line.startswith("Tr:"))
    replace_line(calib, n, "Tr: " + " ".join(["2"] * 12))
    refused_prepare(sk_root, tmp_path, "calib.txt", "Tr")


def test_prepare_a_sequence_the_dataset_lacks(sk_tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert_refused(run_pc2d(*prepare_args(sk_tiny, out, "--sequences", "07")), "sequences/07", "has: 00")
    assert not out.exists()
