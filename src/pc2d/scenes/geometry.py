"""Per-scan geometry: the sensor-frame crop, registration into the scene frame, voxel downsampling."""

from __future__ import annotations

import numpy as np


def crop_mask(points: np.ndarray, radius_close: float, box_far: list[list[float]]) -> np.ndarray:
    """Points kept by the authors' crop (docs/paper-fidelity.md, "Data and scenes"), in the scan's own sensor frame.

    "near" is the cube |x|,|y|,|z| < radius_close (not a sphere, despite the name); "far" is anything outside
    ``box_far`` on any axis. Kept = not near and not far.
    """
    xyz = points[:, :3]
    near = np.all(np.abs(xyz) < radius_close, axis=1)
    box = np.asarray(box_far, dtype=np.float64)
    inside = np.all((xyz >= box[:, 0]) & (xyz <= box[:, 1]), axis=1)
    return inside & ~near


def relative_poses(poses: np.ndarray, ref: int = 0) -> np.ndarray:
    """inv(T_ref) @ T_i for every pose: each scan's sensor frame -> the scene (reference scan) frame."""
    poses = np.asarray(poses, dtype=np.float64)
    return np.linalg.inv(poses[ref]) @ poses


def transform(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Apply a 4x4 pose to (N, 3) points; computed in float64, returned as float32."""
    p = np.asarray(points[:, :3], dtype=np.float64)
    return (p @ pose[:3, :3].T + pose[:3, 3]).astype(np.float32)


def voxel_downsample(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """One representative point per voxel of side ``voxel``, and the map from every point to it.

    Returns ``rep_index`` (M,) (the first point of each voxel, in voxel-key order) and ``inverse`` (N,) with
    ``rep_index[inverse[i]]`` the representative of point i, so values computed on ``points[rep_index]`` reach
    every original point as ``values[inverse]``. ``voxel <= 0`` keeps every point.
    """
    n = len(points)
    if voxel <= 0 or n == 0:
        idx = np.arange(n, dtype=np.int64)
        return idx, idx.copy()
    _, flat = voxel_keys(points, voxel)
    _, rep_index, inverse = np.unique(flat, return_index=True, return_inverse=True)
    return rep_index.astype(np.int64), inverse.astype(np.int64).ravel()


def voxel_keys(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Integer voxel coordinates (N, 3) of ``points`` shifted to start at 0, and one int64 key per point that
    orders like the coordinates (x, then y, then z): a 1-D ``np.unique`` of the keys groups the voxels several
    times faster than ``np.unique(coords, axis=0)``, which sorts rows as byte strings."""
    grid = np.floor(np.asarray(points[:, :3], dtype=np.float64) / voxel).astype(np.int64)
    grid -= grid.min(axis=0)
    span = grid.max(axis=0) + 1
    return grid, (grid[:, 0] * span[1] + grid[:, 1]) * span[2] + grid[:, 2]
