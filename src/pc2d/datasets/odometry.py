"""LiDAR poses for recordings that have none: KISS-ICP odometry over the scans of a folder (``pc2d poses``).

The paper's authors took SynLiDAR's poses from KISS-ICP too. Each scan is registered to KISS-ICP's local map in
turn; the first scan's frame is the world frame, so the first pose is the identity. By default the points on
each scan's ground plane are left out of registration (see ``estimate_poses``). Scans without per-point
timestamps are taken as instantaneous (deskewing off). ``max_range`` bounds the points KISS-ICP uses and sets
its voxel size (range / 100, KISS-ICP's own default rule) unless ``voxel_size`` is given.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.errors import ConfigError, DataError, MissingDependencyError

GROUND = ("drop", "keep")  # what registration does with the ground points


def kiss_config(max_range: float = 100.0, voxel_size: float | None = None, deskew: bool = False) -> Any:
    """KISS-ICP's configuration with its defaults; deskewing only for scans with per-point timestamps."""
    try:
        from kiss_icp.config import KISSConfig
    except ImportError:
        raise MissingDependencyError("pose estimation needs KISS-ICP: pip install kiss-icp") from None
    cfg = KISSConfig()
    cfg.data.max_range, cfg.data.deskew = float(max_range), deskew
    cfg.mapping.voxel_size = float(voxel_size) if voxel_size else float(max_range) / 100.0
    return cfg


def estimate_poses(seq: Any, max_range: float = 100.0, voxel_size: float | None = None,
                   ground: str = "drop", progress: bool = True) -> np.ndarray:
    """(F, 4, 4) LiDAR poses (scan -> frame of scan 0) of a scan folder (``folder.Sequence``).

    ``ground="drop"`` registers only the points 1 m above each scan's ground plane (``scenes.ground``): on the
    synthetic world the ground's ring pattern, the same in every scan, holds ICP near zero motion (25% of the
    motion lost on the tiny world); ``keep`` gives KISS-ICP every point, as its own pipeline does. Scans with
    per-point timestamps (all of them, or none) are deskewed.
    """
    from kiss_icp.kiss_icp import KissICP
    from tqdm import tqdm

    from pc2d.scenes.ground import above_ground

    if ground not in GROUND:
        raise ConfigError(f"ground must be one of {', '.join(GROUND)}, not {ground!r}")
    deskew = seq.points_and_times(0)[1] is not None
    odometry = KissICP(kiss_config(max_range, voxel_size, deskew))
    poses = np.empty((seq.num_scans, 4, 4))
    for i in tqdm(range(seq.num_scans), desc="KISS-ICP", unit="scan", disable=not progress):
        points, times = seq.points_and_times(i)
        if deskew and times is None:
            raise DataError(seq.scan_path(i), "has no per-point timestamps but the first scan has (deskewing)")
        xyz = np.asarray(points[:, :3], dtype=np.float64)
        keep = above_ground(xyz) if ground == "drop" else np.ones(len(xyz), dtype=bool)
        odometry.register_frame(xyz[keep], times[keep] if deskew else np.empty(0))
        poses[i] = odometry.last_pose
    return poses


def write_estimated_poses(seq: Any, max_range: float = 100.0, voxel_size: float | None = None,
                          ground: str = "drop", progress: bool = True) -> Path:
    """Estimate the folder's poses and write them as its poses file (KITTI rows); returns the file."""
    from pc2d.datasets.semantickitti import write_poses

    poses = estimate_poses(seq, max_range, voxel_size, ground, progress)
    try:
        write_poses(seq.poses_path, poses)
    except OSError as e:
        raise DataError(seq.poses_path, f"cannot be written ({e.strerror}): copy the scans to a writable folder, "
                                        "or run pc2d poses there") from None
    return Path(seq.poses_path)


def ensure_poses(seq: Any, max_range: float = 100.0, ground: str = "drop", progress: bool = True) -> Path:
    """The folder's poses file; estimated with KISS-ICP and written beside the scans when it is missing."""
    path = Path(seq.poses_path)
    if not path.exists():
        print(f"{path}: no poses file, estimating the poses with KISS-ICP (pc2d poses) ...", file=sys.stderr)
        write_estimated_poses(seq, max_range, ground=ground, progress=progress)
        print(f"wrote {path} ({seq.num_scans} poses, KITTI rows)", file=sys.stderr)
    return path


# ------------------------------------------------------------------------------------- accuracy (true poses)
def path_lengths(poses: np.ndarray) -> np.ndarray:
    """(F,) distance travelled (m) from scan 0 to each scan."""
    steps = np.linalg.norm(np.diff(np.asarray(poses)[:, :3, 3], axis=0), axis=1)
    return np.r_[0.0, np.cumsum(steps)]


def rotation_angle_deg(R: np.ndarray) -> float:
    """The angle of a rotation (its top-left 3x3), in degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R[:3, :3]) - 1) / 2, -1.0, 1.0))))


def drift(estimated: np.ndarray, true: np.ndarray, lengths: tuple[float, ...] = (5.0, 10.0, 20.0)) -> dict[str, float]:
    """KITTI's odometry error on segments of ``lengths`` metres (KITTI: 100-800 m; shorter for short
    sequences): mean translation error in % of the segment length and rotation error in deg/100 m."""
    dist = path_lengths(true)
    t_err, r_err = [], []
    for i in range(len(true)):
        for length in lengths:
            j = int(np.searchsorted(dist, dist[i] + length))
            if j >= len(true):
                continue
            rel_true = np.linalg.inv(true[i]) @ true[j]
            rel_est = np.linalg.inv(estimated[i]) @ estimated[j]
            err = np.linalg.inv(rel_true) @ rel_est
            t_err.append(np.linalg.norm(err[:3, 3]) / length)
            r_err.append(rotation_angle_deg(err) / length)
    if not t_err:
        return {"translation_pct": float("nan"), "rotation_deg_per_100m": float("nan"), "segments": 0}
    return {"translation_pct": 100 * float(np.mean(t_err)), "rotation_deg_per_100m": 100 * float(np.mean(r_err)),
            "segments": len(t_err)}


def registered_share(seq: Any, estimated: np.ndarray, true: np.ndarray, tolerance: float = 0.05) -> float:
    """Share of all scan points that the estimated poses put within ``tolerance`` (m) of where the true poses
    put them (both trajectories start at scan 0's frame)."""
    close = total = 0
    for i in range(seq.num_scans):
        xyz = np.asarray(seq.points(i)[:, :3], dtype=np.float64)
        offset = xyz @ (estimated[i] - true[i])[:3, :3].T + (estimated[i] - true[i])[:3, 3]
        close += int((np.linalg.norm(offset[:, :3], axis=1) < tolerance).sum())
        total += len(xyz)
    return close / max(total, 1)
