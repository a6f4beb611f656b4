"""Per-view culling of a large scene by spatial cells, so that a view only touches the points it can see.

A 60-scan scene spans a few hundred metres while a view sees at most ``far`` metres (30 m for back-projection,
100 m for rendering): most points of every view are culled anyway, but the renderer and the back-projection
would still read and project all of them. Points are sorted once into cubic cells of ``cell`` metres; per
view, a cell whose bounding sphere lies outside one of the six planes of the view's frustum (image
borders widened by the splat margin, depth range [near, far]) is skipped as a whole. The kept points are
exactly a superset of those the view can draw or see, so renders and votes do not change.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor


class CellIndex:
    """Scene points grouped by cubic cell, with one bounding sphere per cell."""

    def __init__(self, points: Tensor, cell: float = 4.0):
        ijk = torch.floor(points / cell).to(torch.int64)
        ijk -= ijk.min(0).values
        span = ijk.max(0).values + 1
        key = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
        self.order = torch.argsort(key, stable=True)  # sorted position -> scene index
        self.sorted = points.index_select(0, self.order)
        _, counts = torch.unique_consecutive(key.index_select(0, self.order), return_counts=True)
        self.counts = counts
        self.starts = torch.cumsum(counts, 0) - counts
        cell_of = torch.repeat_interleave(torch.arange(len(counts), device=points.device), counts)
        lo = torch.full((len(counts), 3), float("inf"), device=points.device)
        hi = torch.full((len(counts), 3), float("-inf"), device=points.device)
        idx = cell_of[:, None].expand(-1, 3)
        lo.scatter_reduce_(0, idx, self.sorted, "amin")
        hi.scatter_reduce_(0, idx, self.sorted, "amax")
        self.centres = (lo + hi) / 2
        self.radii = torch.linalg.norm(hi - lo, dim=1) / 2

    def select(self, camera, near: float, far: float, margin_px: float = 0.0) -> tuple[Tensor, Tensor]:
        """``(points, scene_index)`` of the cells that may intersect the view's frustum: the points (M, 3) in
        cell order and, for each, its index in the scene."""
        planes = frustum_planes(camera, near, far, margin_px).to(self.centres)
        dist = self.centres @ planes[:, :3].T + planes[:, 3]
        keep = torch.nonzero((dist >= -self.radii[:, None]).all(1)).squeeze(1)
        counts = self.counts.index_select(0, keep)
        starts = self.starts.index_select(0, keep)
        # positions of the kept cells' points: each cell's start, repeated, plus a running offset inside it
        offsets = torch.cumsum(counts, 0) - counts
        pos = torch.repeat_interleave(starts - offsets, counts) + torch.arange(int(counts.sum()),
                                                                               device=counts.device)
        return self.sorted.index_select(0, pos), self.order.index_select(0, pos)


def frustum_planes(camera, near: float, far: float, margin_px: float = 0.0) -> Tensor:
    """(6, 4) world-frame planes ``n . p + d >= 0`` (unit ``n``) bounding what the camera can project.

    Image borders are widened by ``margin_px`` pixels (a splat of size k reaches (k - 1) / 2 pixels past its
    centre); the depth range is [near, far].
    """
    K = np.asarray(camera.K, np.float64)
    e3 = np.array([0.0, 0.0, 1.0])
    m = float(margin_px)
    cam = np.stack([
        K[0] + m * e3, (camera.width + m) * e3 - K[0],  # u >= -m, u <= W + m
        K[1] + m * e3, (camera.height + m) * e3 - K[1],  # v >= -m, v <= H + m
        e3, -e3,  # z >= near, z <= far
    ])
    offsets = np.array([0.0, 0.0, 0.0, 0.0, -near, far])
    T = np.asarray(camera.world_to_cam, np.float64)
    R, t = T[:3, :3], T[:3, 3]
    normals = cam @ R  # (R^T n_c) for every row
    d = cam @ t + offsets
    scale = np.linalg.norm(normals, axis=1)
    return torch.from_numpy(np.c_[normals / scale[:, None], d / scale]).float()
