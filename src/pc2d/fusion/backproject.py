"""Point <-> pixel association of one view: pure torch functions of (points, K, world_to_cam, depth map).

Pixel convention (the renderer's, ``pc2d.render.zbuffer``): pixel ``(row, col)`` covers ``[col, col + 1) x
[row, row + 1)`` in image coordinates, so a point at ``(u, v)`` falls in pixel ``(floor(v), floor(u))`` and the
pixel's centre is ``(col + 0.5, row + 0.5)``. Every point that falls in a
pixel gets that pixel's scores (not only the z-buffer winner); the depth crop and the occlusion test decide.
"""

from __future__ import annotations

import torch
from torch import Tensor

from pc2d.render.zbuffer import chunk_bounds


def as_tensor(a, device: torch.device | str, dtype: torch.dtype = torch.float32) -> Tensor:
    """A numpy array or tensor on ``device`` with ``dtype`` (no copy when it already is)."""
    return torch.as_tensor(a).to(device=device, dtype=dtype)


def pixel_centres(K: Tensor, width: int, height: int) -> Tensor:
    """(H*W, 3) camera-frame ray directions with z = 1 through every pixel centre (row-major)."""
    v, u = torch.meshgrid(torch.arange(height, dtype=K.dtype, device=K.device) + 0.5,
                          torch.arange(width, dtype=K.dtype, device=K.device) + 0.5, indexing="ij")
    uv1 = torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(width * height, dtype=K.dtype, device=K.device)], 1)
    return uv1 @ torch.linalg.inv(K).T


def visible_points(points: Tensor, projection: Tensor, width: int, height: int, depth_map: Tensor | None,
                   near: float, far: float, delta: float, ranges: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Indices of the points a view sees and of the pixel each falls in.

    Keeps points whose camera depth lies in ``[near, far]``, that fall inside the image and, when a
    ``depth_map`` (H, W) is given, pass ``depth <= depth_map[pixel] + delta``. ``projection`` is the (3, 4)
    matrix ``K @ world_to_cam[:3]`` (world point -> homogeneous pixel ``(u z, v z, z)``). ``ranges`` (R, 2)
    ``[start, stop)`` rows, when given, restrict the test to those slices of ``points`` (a culled superset of
    what the view sees, read in place). Returns ``(point_index, pixel_index)``, both (P,) int64, ascending in
    the point index; pixel index = row * width + col.
    """
    P = projection.to(device=points.device, dtype=points.dtype)
    flat_depth = None if depth_map is None else depth_map.reshape(-1)
    parts = [_visible_chunk(points[a:b], a, P, width, height, flat_depth, near, far, delta)
             for a, b in chunk_bounds(points.shape[0], ranges)]
    if not parts:
        empty = torch.zeros(0, dtype=torch.int64, device=points.device)
        return empty, empty
    return torch.cat([i for i, _ in parts]), torch.cat([p for _, p in parts])


def _visible_chunk(points: Tensor, offset: int, P: Tensor, width: int, height: int, depth: Tensor | None,
                   near: float, far: float, delta: float) -> tuple[Tensor, Tensor]:
    """``visible_points`` on one contiguous slice whose first point has index ``offset``.

    The depth crop runs first on one dot product per point, so the rest of the work is on the (much
    smaller) kept set.
    """
    z = torch.mv(points, P[2, :3]).add_(P[2, 3])
    idx = torch.nonzero((z >= near) & (z <= far)).squeeze(1)
    z = z.index_select(0, idx)
    uv = torch.addmm(P[:2, 3:], P[:2, :3], points.index_select(0, idx).T).div_(z).floor_()  # (2, M) col, row
    keep = (uv[0] >= 0) & (uv[0] < width) & (uv[1] >= 0) & (uv[1] < height)
    pix = (uv[1] * width + uv[0]).long()
    if depth is not None:
        keep &= z <= depth.index_select(0, pix.clamp_(0, width * height - 1)) + delta
    keep = torch.nonzero(keep).squeeze(1)
    return idx.index_select(0, keep).add_(offset), pix.index_select(0, keep)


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
    eroded = -torch.nn.functional.max_pool2d(-padded, 2 * pad + 1, stride=1)
    closed = torch.minimum(torch.nn.functional.max_pool2d(eroded, 2 * pad + 1, stride=1)[0, 0], d)
    return torch.where(closed >= big, torch.full_like(closed, float("inf")), closed)
