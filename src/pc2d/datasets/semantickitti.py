"""SemanticKITTI native format (also used by SynLiDAR): readers, writers and a sequence view.

Dataset root layout::

    <root>/sequences/<seq>/
      velodyne/NNNNNN.bin         float32 (N, 4): x, y, z, remission
      labels/NNNNNN.label         uint32 (N,): semantic = v & 0xFFFF, instance = v >> 16
      image_2/NNNNNN.png          left colour camera (optional)
      image_2_labels/NNNNNN.png   pc2d extension (optional): per-pixel raw semantic ids of image_2,
                                  uint8 PNG when every id < 256, else uint16 PNG
      poses.txt                   one 3x4 row-major pose per scan (SemanticKITTI: left-camera frame)
      calib.txt                   "P0: ..", .., "Tr: .." (3x4 each), Tr = LiDAR -> camera 0
      times.txt                   one timestamp (s) per scan

Predictions and pseudo-labels go in a parallel tree, ``<pred>/sequences/<seq>/predictions/NNNNNN.label``
(uint32 raw ids), which is what semantic-kitti-api's ``evaluate_semantics.py`` reads.

SemanticKITTI poses are camera poses: the LiDAR pose is ``inv(Tr) @ P @ Tr``. SynLiDAR poses (from
SynLiDAR_with_poses) are LiDAR poses already, which ``Sequence(..., lidar_frame_poses=True)`` uses as they are.
"""

from __future__ import annotations

import re
from functools import cached_property
from pathlib import Path

import numpy as np

from pc2d.errors import DataError, warn
from pc2d.io import atomic_path, write_bytes, write_text

CALIB_KEYS = ("P0", "P1", "P2", "P3", "Tr")
FRAME_NAME = re.compile(r"\d+")  # scan stems: 000000, 000001, ... (anything else in velodyne/ is not a scan)


def is_layout_name(name: str) -> bool:
    """Whether a folder entry may be data: hidden and temporary names (``.00.tmp-PID``) never are."""
    return not name.startswith(".")


def record_count(path: str | Path, record_bytes: int, what: str) -> int:
    """Number of fixed-size records of a binary scan file, blaming the file itself when its size does not fit."""
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "scan file not found" if not path.exists() else "is not a file")
    size = path.stat().st_size
    if size % record_bytes:
        raise DataError(path, f"size {size} bytes is not a multiple of {record_bytes} ({what} per point)")
    return size // record_bytes


def read_points(path: str | Path) -> np.ndarray:
    """Read a ``.bin`` scan as (N, 4) float32; the size must be a multiple of 16 bytes and every value finite."""
    record_count(path, 16, "4 float32")
    points = np.fromfile(path, dtype=np.float32).reshape(-1, 4)
    check_finite(path, points[:, :3])
    check_finite(path, points[:, 3:], "intensity")
    return points


def check_finite(path: str | Path | None, values: np.ndarray, what: str = "coordinates") -> None:
    """Reject NaN/inf coordinates or intensities early: they silently poison voxelisation, KNN, equalisation
    and rendering downstream."""
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise DataError(path, f"{int(bad.sum())} points have NaN/inf {what} (first at index {first})")


def write_points(path: str | Path, points: np.ndarray) -> None:
    """Write (N, 4) float32 x, y, z, remission as a ``.bin`` scan."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 4:
        raise ValueError(f"points must be (N, 4), got {points.shape}")
    write_bytes(path, np.ascontiguousarray(points, dtype=np.float32).tobytes())


def read_labels(path: str | Path, num_points: int | None = None) -> np.ndarray:
    """Read a ``.label`` file as (N,) uint32 (full values); check the count against the scan's if given."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "label file not found")
    size = path.stat().st_size
    if size % 4:
        raise DataError(path, f"size {size} bytes is not a multiple of 4 (one uint32 per point)")
    labels = np.fromfile(path, dtype=np.uint32)
    if num_points is not None and labels.size != num_points:
        raise DataError(path, f"has {labels.size} labels but the scan has {num_points} points")
    return labels


def write_labels(path: str | Path, semantic: np.ndarray, instance: np.ndarray | None = None) -> None:
    """Write semantic (and instance) ids as uint32 ``(instance << 16) | semantic``."""
    semantic = np.asarray(semantic).astype(np.int64).ravel()
    if semantic.size and (semantic.min() < 0 or semantic.max() > 0xFFFF):
        raise ValueError("semantic ids must lie in 0..65535")
    value = semantic.astype(np.uint32)
    if instance is not None:
        instance = np.asarray(instance).astype(np.int64).ravel()
        if instance.shape != semantic.shape:
            raise ValueError(f"instance has {instance.size} ids, semantic {semantic.size}")
        if instance.size and (instance.min() < 0 or instance.max() > 0xFFFF):
            raise ValueError("instance ids must lie in 0..65535")
        value |= instance.astype(np.uint32) << np.uint32(16)
    write_bytes(path, value.tobytes())


def _matrix_rows(path: Path, what: str) -> np.ndarray:
    """Parse whitespace-separated rows of 12 numbers into (F, 4, 4) homogeneous matrices."""
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise DataError(path, f"line {n}: not numbers") from None
        if len(values) != 12:
            raise DataError(path, f"line {n}: {len(values)} values, a {what} row needs 12 (3x4)")
        if not np.isfinite(values).all():
            raise DataError(path, f"line {n}: NaN/inf in a {what} row")
        if not is_rigid(np.reshape(values, (3, 4))):
            raise DataError(path, f"line {n}: the {what}'s 3x3 part is not a rotation")
        rows.append(values)
    return _to_homogeneous(np.array(rows, dtype=np.float64).reshape(-1, 12))


def is_rigid(m: np.ndarray, tol: float = 1e-2) -> bool:
    """Whether the 3x3 part of a 3x4 transform is a rotation (an all-zero or scaled row would make every pose
    after it singular or distorted)."""
    r = np.asarray(m, dtype=np.float64)[:3, :3]
    return bool(np.abs(r.T @ r - np.eye(3)).max() < tol and np.linalg.det(r) > 0)


def _to_homogeneous(rows: np.ndarray) -> np.ndarray:
    out = np.zeros((len(rows), 4, 4))
    out[:, :3, :] = rows.reshape(-1, 3, 4)
    out[:, 3, 3] = 1.0
    return out


def _format_row(m: np.ndarray) -> str:
    return " ".join(f"{v:.12e}" for v in np.asarray(m, dtype=np.float64)[:3, :4].ravel())


def read_poses(path: str | Path) -> np.ndarray:
    """Read ``poses.txt`` as (F, 4, 4) float64."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "poses file not found")
    poses = _matrix_rows(path, "pose")
    if not len(poses):
        raise DataError(path, "poses file is empty")
    return poses


def write_poses(path: str | Path, poses: np.ndarray) -> None:
    """Write (F, 4, 4) poses as ``poses.txt`` rows (top 3x4, row-major)."""
    write_text(path, "".join(_format_row(p) + "\n" for p in np.asarray(poses)))


def read_calib(path: str | Path) -> dict[str, np.ndarray]:
    """Read ``calib.txt`` into {key: (4, 4) float64}; ``Tr`` must be present."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "calibration file not found (SemanticKITTI needs calib.txt for its Tr row)")
    calib: dict[str, np.ndarray] = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        key, sep, rest = line.partition(":")
        try:
            values = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError:
            raise DataError(path, f"line {n}: not numbers") from None
        if not sep or values.size != 12:
            raise DataError(path, f"line {n}: expected 'KEY: 12 numbers'")
        if not np.isfinite(values).all():
            raise DataError(path, f"line {n}: NaN/inf in the {key.strip()} matrix")
        calib[key.strip()] = _to_homogeneous(values[None])[0]
    if "Tr" not in calib:
        raise DataError(path, "no 'Tr' row (the LiDAR -> camera transform)")
    if not is_rigid(calib["Tr"]):
        raise DataError(path, "the Tr row's 3x3 part is not a rotation (Tr is the rigid LiDAR -> camera transform)")
    return calib


def write_calib(path: str | Path, calib: dict[str, np.ndarray]) -> None:
    """Write {key: 3x4 or 4x4} as ``calib.txt`` (P0..P3 first, then Tr, then any other key)."""
    keys = [k for k in CALIB_KEYS if k in calib] + [k for k in calib if k not in CALIB_KEYS]
    write_text(path, "".join(f"{k}: {_format_row(_pad(calib[k]))}\n" for k in keys))


def _pad(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    if m.shape == (3, 4):
        m = np.vstack([m, [0.0, 0.0, 0.0, 1.0]])
    if m.shape != (4, 4):
        raise ValueError(f"calibration matrices must be 3x4 or 4x4, got {m.shape}")
    return m


def read_times(path: str | Path) -> np.ndarray:
    """Read ``times.txt`` as (F,) float64 seconds."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "times file not found")
    try:
        times = np.loadtxt(path, dtype=np.float64, ndmin=1)
    except ValueError as e:
        raise DataError(path, f"not one number per line ({e})") from None
    if not np.isfinite(times).all():
        raise DataError(path, f"line {int(np.flatnonzero(~np.isfinite(times))[0]) + 1}: NaN/inf timestamp")
    return times


def write_times(path: str | Path, times: np.ndarray) -> None:
    """Write timestamps (s), one per line."""
    write_text(path, "".join(f"{t:.6e}\n" for t in np.asarray(times, dtype=np.float64).ravel()))


def camera_to_lidar_poses(cam_poses: np.ndarray, Tr: np.ndarray) -> np.ndarray:
    """SemanticKITTI camera-frame poses -> LiDAR poses: ``inv(Tr) @ P @ Tr`` (semantic-kitti-api convention)."""
    return np.linalg.inv(Tr) @ np.asarray(cam_poses) @ Tr


def lidar_to_camera_poses(lidar_poses: np.ndarray, Tr: np.ndarray) -> np.ndarray:
    """Inverse of ``camera_to_lidar_poses``: ``Tr @ T @ inv(Tr)`` (what a writer puts in poses.txt)."""
    return Tr @ np.asarray(lidar_poses) @ np.linalg.inv(Tr)


def write_image_labels(path: str | Path, mask: np.ndarray) -> None:
    """Write a per-pixel raw-id mask as PNG: uint8 when every id < 256, else uint16 (lossless either way)."""
    from PIL import Image

    mask = np.asarray(mask)
    if mask.ndim != 2 or (mask.size and (mask.min() < 0 or mask.max() > 0xFFFF)):
        raise ValueError("image label mask must be (H, W) with ids in 0..65535")
    image = Image.fromarray(mask.astype(np.uint8 if mask.max(initial=0) < 256 else np.uint16))
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG")


def read_image_labels(path: str | Path) -> np.ndarray:
    """Read a per-pixel raw-id PNG mask as (H, W) int64."""
    from PIL import Image

    path = Path(path)
    if not path.exists():
        raise DataError(path, "image label mask not found")
    with Image.open(path) as im:
        return np.asarray(im).astype(np.int64)


def prediction_path(pred_root: str | Path, seq: str, frame: str) -> Path:
    """``<pred>/sequences/<seq>/predictions/<frame>.label`` (the semantic-kitti-api layout)."""
    return Path(pred_root) / "sequences" / seq / "predictions" / f"{frame}.label"


def write_prediction(pred_root: str | Path, seq: str, frame: str, raw_ids: np.ndarray) -> Path:
    """Write one scan's predicted (or pseudo-) labels as uint32 raw ids; returns the file written."""
    path = prediction_path(pred_root, seq, frame)
    write_labels(path, raw_ids)
    return path


def sequence_names(root: str | Path) -> list[str]:
    """The sequence folders under ``<root>/sequences``, sorted (hidden and temporary folders are not sequences)."""
    seq_dir = Path(root) / "sequences"
    if not seq_dir.is_dir():
        raise DataError(seq_dir, "not a dataset root: no 'sequences' folder")
    return sorted(p.name for p in seq_dir.iterdir() if p.is_dir() and is_layout_name(p.name))


def scan_frames(velodyne: Path) -> list[str]:
    """The frame ids of ``velodyne/``: ``<digits>.bin`` files; anything else there is skipped with a warning."""
    frames, stray = [], []
    for p in velodyne.iterdir():
        if not is_layout_name(p.name):
            continue
        if p.suffix == ".bin" and FRAME_NAME.fullmatch(p.stem) and p.is_file():
            frames.append(p.stem)
        else:
            stray.append(p.name)
    if stray:
        shown = ", ".join(sorted(stray)[:3]) + (", ..." if len(stray) > 3 else "")
        warn(velodyne, f"ignored {len(stray)} entr{'y' if len(stray) == 1 else 'ies'} that are not "
                       f"NNNNNN.bin scans: {shown}")
    return sorted(frames)


class Sequence:
    """One sequence of a SemanticKITTI-format dataset; files are read on demand."""

    def __init__(self, root: str | Path, seq: str, lidar_frame_poses: bool = False):
        self.root = Path(root)
        self.seq = seq
        self.dir = self.root / "sequences" / seq
        self.lidar_frame_poses = lidar_frame_poses
        if not self.dir.is_dir():
            known = sequence_names(self.root)
            raise DataError(self.dir, f"sequence not found (the dataset has: {', '.join(known) or 'none'})")
        if not (self.dir / "velodyne").is_dir():
            raise DataError(self.dir / "velodyne", "sequence has no velodyne folder")
        self.frames: list[str] = scan_frames(self.dir / "velodyne")
        if not self.frames:
            raise DataError(self.dir / "velodyne", "no .bin scans")

    @property
    def num_scans(self) -> int:
        """Number of scans in the sequence."""
        return len(self.frames)

    def scan_path(self, i: int) -> Path:
        """The ``.bin`` of scan ``i``."""
        return self.dir / "velodyne" / f"{self.frames[i]}.bin"

    @property
    def has_labels(self) -> bool:
        """Whether the sequence is labelled (a ``labels`` folder): then every scan needs its ``.label``."""
        return (self.dir / "labels").is_dir()

    def label_path(self, i: int) -> Path:
        """The ``.label`` of scan ``i`` (may not exist: test sequences have none)."""
        return self.dir / "labels" / f"{self.frames[i]}.label"

    def num_points(self, i: int) -> int:
        """Points of scan ``i`` from its file size (a size that is not a multiple of 16 blames the ``.bin``)."""
        return record_count(self.scan_path(i), 16, "4 float32")

    def points(self, i: int) -> np.ndarray:
        """Scan ``i`` as (N, 4) float32 in its own LiDAR frame."""
        return read_points(self.scan_path(i))

    def labels(self, i: int, num_points: int | None = None) -> np.ndarray | None:
        """Raw semantic ids (N,) uint32 of scan ``i`` (low 16 bits), or None without a label file."""
        path = self.label_path(i)
        if not path.exists():
            return None
        if num_points is None:
            num_points = self.num_points(i)
        return read_labels(path, num_points) & np.uint32(0xFFFF)

    @cached_property
    def calib(self) -> dict[str, np.ndarray]:
        """The sequence's ``calib.txt``."""
        return read_calib(self.dir / "calib.txt")

    @cached_property
    def lidar_poses(self) -> np.ndarray:
        """(F, 4, 4) LiDAR poses in the sequence frame, one per scan (checked against the scan count)."""
        path = self.dir / "poses.txt"
        poses = read_poses(path)
        if len(poses) < self.num_scans:
            raise DataError(path, f"has {len(poses)} poses but the sequence has {self.num_scans} scans")
        poses = poses[: self.num_scans]
        return poses if self.lidar_frame_poses else camera_to_lidar_poses(poses, self.calib["Tr"])

    def times(self) -> np.ndarray:
        """Scan timestamps in seconds."""
        return read_times(self.dir / "times.txt")

    def image_path(self, i: int) -> Path:
        """The left colour image of scan ``i`` (``image_2``)."""
        return self.dir / "image_2" / f"{self.frames[i]}.png"

    def image_label_path(self, i: int) -> Path:
        """The per-pixel raw-id mask of ``image_2`` (pc2d extension, written by the synthetic world)."""
        return self.dir / "image_2_labels" / f"{self.frames[i]}.png"

    def prediction_path(self, i: int, pred_root: str | Path) -> Path:
        """Where the prediction of scan ``i`` lives in a prediction tree."""
        return prediction_path(pred_root, self.seq, self.frames[i])


def camera_masks(root: str | Path, sequences: list[str] | None = None) -> list[tuple[Path, Path]]:
    """(image_2, image_2_labels) pairs of a SemanticKITTI-format dataset; frames without a mask are skipped."""
    root = Path(root)
    pairs = []
    for seq in sequences or sequence_names(root):
        d = root / "sequences" / seq
        for image in sorted((d / "image_2").glob("*.png")):
            mask = d / "image_2_labels" / image.name
            if mask.exists():
                pairs.append((image, mask))
    if not pairs:
        raise DataError(root, "no camera images with masks (sequences/XX/image_2 + image_2_labels)")
    return pairs
