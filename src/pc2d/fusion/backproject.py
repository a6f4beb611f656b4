"""Point <-> pixel association of one view: pure torch functions of (points, K, world_to_cam, depth map).

Pixel convention (the renderer's, ``pc2d.render.zbuffer``): pixel ``(row, col)`` covers ``[col, col + 1) x
[row, row + 1)`` in image coordinates, so a point at ``(u, v)`` falls in pixel ``(floor(v), floor(u))`` and the
pixel's centre is ``(col + 0.5, row + 0.5)``. Every point that falls in a
pixel gets that pixel's scores (not only the z-buffer winner); the depth crop and the occlusion test decide.
"""

from __future__ import annotations

import torch
from torch import Tensor

from pc2d.render.zbuffer import chunk_bounds, homogeneous, pixel_test


def as_tensor(a, device: torch.device | str, dtype: torch.dtype = torch.float32) -> Tensor:
    """A numpy array or tensor on ``device`` with ``dtype`` (no copy when it already is)."""
    return torch.as_tensor(a).to(device=device, dtype=dtype)


def pixel_centres(K: Tensor, width: int, height: int) -> Tensor:
    """(H*W, 3) camera-frame ray directions with z = 1 through every pixel centre (row-major)."""
    v, u = torch.meshgrid(torch.arange(height, dtype=K.dtype, device=K.device) + 0.5,
                          torch.arange(width, dtype=K.dtype, device=K.device) + 0.5, indexing="ij")
    uv1 = torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(width * height, dtype=K.dtype, device=K.device)], 1)
    return uv1 @ torch.linalg.inv(K).T


def in_view(points: Tensor, projection: Tensor, width: int, height: int, near: float, far: float,
            ranges: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
    """The points whose camera depth lies in ``[near, far]`` and that fall inside the image.

    ``projection`` is the (3, 4) matrix ``K @ world_to_cam[:3]`` (world point -> homogeneous pixel
    ``(u z, v z, z)``). ``ranges`` (R, 2) ``[start, stop)`` rows, when given, restrict the test to those
    slices of ``points`` (a culled superset of what the view sees, read in place). Returns ``(point_index,
    pixel_index, depth)``: (P,) int64 ascending, (P,) int64 row * width + col, (P,) camera depth.
    """
    P = projection.to(device=points.device, dtype=points.dtype)
    parts = [_in_view_chunk(points[a:b], a, P, width, height, near, far)
             for a, b in chunk_bounds(points.shape[0], ranges)]
    if not parts:
        empty = torch.zeros(0, dtype=torch.int64, device=points.device)
        return empty, empty, torch.zeros(0, dtype=points.dtype, device=points.device)
    idx, pix, z = zip(*parts)
    return torch.cat(idx), torch.cat(pix), torch.cat(z)


def occlusion_test(point_index: Tensor, pixel_index: Tensor, depth: Tensor, depth_map: Tensor,
                   delta: float) -> tuple[Tensor, Tensor]:
    """The ``(point_index, pixel_index)`` of ``in_view`` points with ``depth <= depth_map[pixel] + delta``."""
    keep = torch.nonzero(depth <= depth_map.reshape(-1).index_select(0, pixel_index) + delta).squeeze(1)
    return point_index.index_select(0, keep), pixel_index.index_select(0, keep)


def _in_view_chunk(points: Tensor, offset: int, P: Tensor, width: int, height: int, near: float,
                   far: float) -> tuple[Tensor, Tensor, Tensor]:
    """``in_view`` on one contiguous slice whose first point has index ``offset``: the slice is already culled
    to the view's cells, so projecting all of it and compacting once costs less than cropping the depth first.
    The renderer's projection and pixel rule (``pc2d.render.zbuffer.pixel_test``), so that a point falls in the
    pixel it is drawn in."""
    h = homogeneous(points, P)
    col, row, out = pixel_test(h, 0.0, width, height, near, far)
    keep = torch.nonzero(out >= 0).squeeze(1)
    pix = row.index_select(0, keep).mul_(width).add_(col.index_select(0, keep)).to(torch.int64)
    return keep + offset, pix, h[2].index_select(0, keep)


def fill_depth_holes(depth: Tensor, window: int) -> Tensor:
    """Close holes of a point z-buffer (H, W) so that far points seen through gaps count as occluded.

    A morphological closing of nearness (min-pool then max-pool of depth, ``inf`` = empty): gaps narrower than
    ``window`` inside a nearer surface take the surface's depth, while silhouettes and smooth slopes (a
    grazing road) keep their depth exactly. The result is never deeper than the input.
    """
    if window <= 1:
        return depth
    pad = window // 2
    big = torch.finfo(depth.dtype).max
    d = torch.where(torch.isinf(depth), torch.full_like(depth, big), depth)
    # replicate the border so that the image edge does not look like the rim of a hole
    padded = torch.nn.functional.pad(d[None, None], (2 * pad,) * 4, mode="replicate")
    eroded = -_max_pool(-padded, 2 * pad + 1)
    closed = torch.minimum(_max_pool(eroded, 2 * pad + 1)[0, 0], d)
    return torch.where(closed >= big, torch.full_like(closed, float("inf")), closed)


def _max_pool(x: Tensor, k: int) -> Tensor:
    """k x k max pool (stride 1, no padding) as a row pass then a column pass: the same maxima, 1.5x faster."""
    return torch.nn.functional.max_pool2d(torch.nn.functional.max_pool2d(x, (1, k), stride=1), (k, 1), stride=1)
