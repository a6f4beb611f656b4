"""Camera colourisation of a scene: project points into camera images with a z-buffer depth test (§7.2)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import chain

import numpy as np


@dataclass
class CameraView:
    """One camera image and how scene points reach its pixels."""

    image: np.ndarray  # (H, W, 3) uint8
    scene_to_camera: np.ndarray  # (4, 4): scene frame -> the frame the projection expects
    projection: np.ndarray  # (3, 4): camera frame -> homogeneous pixels (KITTI P2; nuScenes [K | 0])


def depth_map(u: np.ndarray, v: np.ndarray, depth: np.ndarray, shape: tuple[int, int], point_size: int) -> np.ndarray:
    """Per-pixel nearest depth of the projected points, each splatted as a point_size x point_size square."""
    from scipy.ndimage import minimum_filter

    h, w = shape
    flat = np.full(h * w, np.inf, dtype=np.float32)
    np.minimum.at(flat, v * w + u, depth.astype(np.float32))
    dm = flat.reshape(h, w)
    return minimum_filter(dm, size=point_size, mode="nearest") if point_size > 1 else dm


def project_visible(points: np.ndarray, view: CameraView, margin: float, max_depth: float,
                    point_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices of the points the camera sees and their pixel (u, v).

    A point is seen if it lands in the image, 0 < depth <= max_depth and depth <= depth_map + margin, where
    the depth map is the z-buffer of all scene points in this view.
    """
    h, w = view.image.shape[:2]
    m = (view.projection @ view.scene_to_camera).astype(np.float32)
    uvw = points @ m[:, :3].T + m[:, 3]
    depth = uvw[:, 2]
    idx = np.flatnonzero((depth > 0) & (depth <= max_depth))
    u = np.floor(uvw[idx, 0] / depth[idx]).astype(np.int64)
    v = np.floor(uvw[idx, 1] / depth[idx]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    idx, u, v, d = idx[inside], u[inside], v[inside], depth[idx][inside]
    dm = depth_map(u, v, d, (h, w), point_size)
    vis = d <= dm[v, u] + margin
    return idx[vis], u[vis], v[vis]


def colourise(points: np.ndarray, intensity: np.ndarray, views: Iterable[CameraView], margin: float = 0.5,
              max_depth: float = 50.0, point_size: int = 3) -> np.ndarray:
    """(N, 3) uint8 camera colour per point; a later view overwrites an earlier one; unseen -> grey intensity."""
    grey = np.clip(np.asarray(intensity, dtype=np.float32) * 255.0, 0, 255).astype(np.uint8)
    rgb = np.repeat(grey[:, None], 3, axis=1)
    for view in views:
        idx, u, v = project_visible(points, view, margin, max_depth, point_size)
        rgb[idx] = view.image[v, u, :3]
    return rgb


def colourise_by_priority(points: np.ndarray, intensity: np.ndarray, cameras: Sequence[Iterable[CameraView]],
                          margin: float = 0.5, max_depth: float = 50.0, point_size: int = 3) -> np.ndarray:
    """``colourise`` over several cameras in priority order: a point keeps the colour of the first camera that
    sees it (within one camera a later view overwrites an earlier one), so the last camera is painted first."""
    return colourise(points, intensity, chain.from_iterable(reversed(cameras)), margin, max_depth, point_size)
