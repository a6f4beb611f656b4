"""Points <-> voxels, per-scan intensity normalisation and input features.

A scan becomes one sample dict (Pointcept style): ``coords`` (M, 3) int32 voxel grid coordinates (>= 0),
``feats`` (M, C) float32 (mean over the voxel's points), ``labels`` (M,) int64 (majority over the voxel's labelled
points, 0 = ignore) and ``inverse`` (N,) int64 mapping every original point to its voxel, so predictions and
metrics come back per original point, in the original order.
"""

from __future__ import annotations

import numpy as np

from pc2d.scenes.geometry import voxel_keys
from pc2d.scenes.intensity import equalise


def voxelize(xyz: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid coords (M, 3) int32 of the occupied voxels (shifted to start at 0), in lexicographic (x, y, z)
    order, and inverse (N,) int64."""
    if len(xyz) == 0:
        return np.zeros((0, 3), np.int32), np.zeros(0, np.int64)
    grid, key = voxel_keys(xyz, voxel_size)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return grid[first].astype(np.int32), inverse.reshape(-1).astype(np.int64)


def voxel_mean(values: np.ndarray, inverse: np.ndarray, num_voxels: int) -> np.ndarray:
    """Mean of per-point ``values`` (N, C) over each voxel -> (M, C) float32."""
    counts = np.bincount(inverse, minlength=num_voxels).astype(np.float64)
    sums = np.stack([np.bincount(inverse, weights=values[:, c], minlength=num_voxels)
                     for c in range(values.shape[1])], axis=1)
    return (sums / np.maximum(counts, 1)[:, None]).astype(np.float32)


def voxel_majority(labels: np.ndarray, inverse: np.ndarray, num_voxels: int, num_classes: int) -> np.ndarray:
    """Most frequent non-zero label of each voxel (0 only where all its points are 0 = ignore) -> (M,) int64."""
    counts = np.bincount(inverse * num_classes + labels, minlength=num_voxels * num_classes)
    counts = counts.reshape(num_voxels, num_classes)[:, 1:]
    return np.where(counts.any(1), counts.argmax(1) + 1, 0).astype(np.int64)


def rows_summing_to_one(values: np.ndarray) -> np.ndarray:
    """(N, C) ``values`` with each row divided by its sum; all-zero rows (ignored points or voxels) stay zero."""
    total = values.sum(1, keepdims=True)
    return np.divide(values, total, out=np.zeros_like(values), where=total > 0)


def normalise_intensity(values: np.ndarray, method: str) -> np.ndarray:
    """Per-scan intensity in [0, 1] whatever the sensor's scale (see ``DataConfig.intensity``)."""
    v = np.asarray(values, dtype=np.float64)
    if method == "equalise":
        return (equalise(v) / 255.0).astype(np.float32)
    top = v.max() if v.size else 0.0
    return (v / top if top > 0 else np.zeros_like(v)).astype(np.float32)


def point_features(xyz: np.ndarray, intensity: np.ndarray, kind: str) -> np.ndarray:
    """Per-point network inputs (N, C): [i, 1], [i, 1, x/10, y/10, z/10], [1] or [x, y, z, i]."""
    ones = np.ones((len(xyz), 1), dtype=np.float32)
    if kind == "constant":
        return ones
    if kind == "xyz_intensity":
        return np.concatenate([xyz, intensity[:, None]], axis=1).astype(np.float32)
    cols = [intensity[:, None].astype(np.float32), ones]
    if kind == "intensity_xyz":
        cols.append((xyz / 10.0).astype(np.float32))
    return np.concatenate(cols, axis=1)


def make_sample(xyz: np.ndarray, intensity: np.ndarray, labels: np.ndarray | None, voxel_size: float,
                features: str, num_classes: int, weights: np.ndarray | None = None,
                targets: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """One scan (already normalised and augmented) as a voxel sample dict; per-point loss ``weights`` become
    each voxel's mean (``weights`` (M,) float32), per-point soft ``targets`` (N, C; zero rows = ignored) the mean
    over each voxel's labelled points, summing to 1 (``targets`` (M, C) float32; zero where all are ignored)."""
    coords, inverse = voxelize(xyz, voxel_size)
    m = len(coords)
    sample = {"coords": coords, "feats": voxel_mean(point_features(xyz, intensity, features), inverse, m),
              "inverse": inverse}
    if labels is not None:
        sample["labels"] = voxel_majority(np.asarray(labels, dtype=np.int64), inverse, m, num_classes)
    if weights is not None:
        sample["weights"] = voxel_mean(np.asarray(weights, dtype=np.float32)[:, None], inverse, m)[:, 0]
    if targets is not None:
        sample["targets"] = rows_summing_to_one(voxel_mean(np.asarray(targets, dtype=np.float32), inverse, m))
    return sample


def collate(samples: list[dict[str, np.ndarray]]) -> dict[str, object]:
    """Batch samples: coords get a batch column ([b, x, y, z]); ``offset`` = cumulative voxel counts."""
    sizes = [len(s["coords"]) for s in samples]
    batch = np.repeat(np.arange(len(samples), dtype=np.int32), sizes)
    out: dict[str, object] = {
        "coords": np.concatenate([batch[:, None], np.concatenate([s["coords"] for s in samples])], axis=1),
        "feats": np.concatenate([s["feats"] for s in samples]),
        "offset": np.cumsum(sizes),
        "inverse": [s["inverse"] for s in samples],
        "batch_size": len(samples),
    }
    for key in ("labels", "weights", "targets"):
        if all(key in s for s in samples):
            out[key] = np.concatenate([s[key] for s in samples])
    return out
