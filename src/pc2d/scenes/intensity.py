"""Intensity equalisation exactly as the authors' release (docs/paper-fidelity.md, "Data and scenes")."""

from __future__ import annotations

import numpy as np


def equalise(values: np.ndarray, lo: float = 0.0, hi: float = 245.0) -> np.ndarray:
    """Histogram-equalise ``values`` onto [lo, hi] (256 bins over (min, max); CDF quantised to uint8).

    ``hist, bins = histogram(v, 256, (min, max))``; ``c = uint8((cdf - cdf.min()) * (hi - lo) /
    (cdf.max() - cdf.min()) + lo)``; result ``interp(v, bins[:-1], c)`` (float64, not divided by 255).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return v
    hist, bins = np.histogram(v, bins=256, range=(v.min(), v.max()))
    cdf = np.cumsum(hist)
    spread = cdf.max() - cdf.min()
    c = ((cdf - cdf.min()) * (hi - lo) / (spread if spread else 1) + lo).astype(np.uint8)
    return np.interp(v, bins[:-1], c)


def equalise_scans(remissions: list[np.ndarray], scene_pass: bool) -> list[np.ndarray]:
    """Per-scan equalisation into [0, 245], then (``scene_pass``) once more over the whole scene; /255.

    SemanticKITTI and SynLiDAR use both passes, nuScenes the per-scan (per-sweep) pass only. Returns float32
    arrays in [0, 245/255], one per scan.
    """
    per_scan = [equalise(r) for r in remissions]
    if not scene_pass:
        return [(v / 255.0).astype(np.float32) for v in per_scan]
    sizes = np.cumsum([len(v) for v in per_scan])[:-1]
    scene = equalise(np.concatenate(per_scan)) / 255.0
    return [s.astype(np.float32) for s in np.split(scene, sizes)]
