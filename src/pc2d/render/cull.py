"""Per-view culling of a large scene by spatial cells, so that a view only touches the points it can see.

A 60-scan scene spans a few hundred metres while a view sees at most ``far`` metres (30 m for back-projection,
100 m for rendering): most points of every view are culled anyway, but the renderer and the back-projection
would still read and project all of them. The points are sorted once per scene into cubic cells of ``cell``
metres, so that every cell is a contiguous slice of the sorted array, with its bounding box. Per view, a cell
whose box lies outside one of the six planes of the view's frustum (image borders widened by a margin, depth
range [near, far]) is skipped; the kept cells come back as a few runs ``[start, stop)`` of sorted positions,
which the renderer and the back-projection read in place (no per-view copy). The kept points are a superset
of those the view can draw or see, and the renderer breaks depth ties by scene index (its ``ids``), so renders
and votes do not change. Working in the sorted order also keeps the per-point accumulators of one view close
together in memory (scatters ~4x faster than in scene order). Both the PC2D datasets (training views) and the
fusion (inference views, back-projection) render through ``render_culled``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from pc2d.render.zbuffer import Render, render

# Runs of kept cells closer than this many points are merged: reading a few culled points costs less than
# another pass of the per-chunk kernels.
MERGE_GAP = 8192
SLACK = 0.01  # metres: float32 rounding of the box test must never cull a point on a frustum plane


class CellIndex:
    """Scene points sorted by cubic cell (``points``, column-major; ``order`` maps a sorted position to the
    scene index), with each cell's slice ``[starts, ends)`` and bounding box (``centres`` +- ``half``)."""

    def __init__(self, points: Tensor, cell: float = 2.0):
        ijk = torch.floor(points / cell).to(torch.int64)
        ijk -= ijk.min(0).values
        span = ijk.max(0).values + 1
        key = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
        self.order = torch.argsort(key, stable=True)
        # column-major (N, 3): a slice's coordinates are three contiguous rows, which the per-view projection
        # (P @ points.T) reads 4x faster than the interleaved rows of a row-major copy
        self.points = points.T.index_select(1, self.order).T
        _, counts = torch.unique_consecutive(key.index_select(0, self.order), return_counts=True)
        self.ends = torch.cumsum(counts, 0)
        self.starts = self.ends - counts
        cell_of = torch.repeat_interleave(torch.arange(len(counts), device=points.device), counts)
        idx = cell_of[:, None].expand(-1, 3)
        lo = torch.full((len(counts), 3), float("inf"), device=points.device)
        hi = torch.full((len(counts), 3), float("-inf"), device=points.device)
        lo.scatter_reduce_(0, idx, self.points, "amin")
        hi.scatter_reduce_(0, idx, self.points, "amax")
        self.centres = (lo + hi) / 2
        self.half = (hi - lo) / 2

    def ranges(self, camera, near: float, far: float, margin_px: float = 0.0, gap: int = MERGE_GAP) -> Tensor:
        """(R, 2) int64 ``[start, stop)`` runs of sorted positions, ascending, covering every cell whose box may
        meet the view's frustum; runs less than ``gap`` points apart are merged."""
        planes = frustum_planes(camera, near, far, margin_px).to(self.centres)
        # a box is outside a plane when even its corner farthest along the normal is behind it
        reach = self.centres @ planes[:, :3].T + planes[:, 3] + self.half @ planes[:, :3].abs().T
        keep = torch.nonzero((reach >= -SLACK).all(1)).squeeze(1)
        if keep.numel() == 0:
            return torch.zeros((0, 2), dtype=torch.int64, device=keep.device)
        starts, ends = self.starts.index_select(0, keep), self.ends.index_select(0, keep)
        first = torch.ones_like(keep, dtype=torch.bool)
        first[1:] = starts[1:] - ends[:-1] > gap
        last = torch.ones_like(first)
        last[:-1] = first[1:]
        return torch.stack([starts[first], ends[last]], 1)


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


def view_ranges(cells: CellIndex | None, camera, near: float, far: float, margin_px: float) -> Tensor | None:
    """The runs of (cell-sorted) points a view may touch; None: all points."""
    return None if cells is None else cells.ranges(camera, near, far, margin_px)


def render_culled(points: Tensor, cells: CellIndex | None, camera, point_size: int, near: float,
                  far: float) -> Render:
    """Render a view of the scene ``points`` from the culled runs of ``cells`` (its cell-sorted copy) when given,
    indexed by scene point, with depth ties broken by scene index: the same render as that of the unsorted,
    unculled scene (per-point features and labels stay in scene order)."""
    if cells is None:
        return render(points, camera, point_size, near, far)
    margin = (point_size - 1) / 2 + 1.0
    return render(cells.points, camera, point_size, near, far, ranges=view_ranges(cells, camera, near, far, margin),
                  ids=cells.order)
