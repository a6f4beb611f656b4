"""Z-buffer point renderer in torch: per pixel, the nearest point (index and camera depth). CPU or CUDA, same code.

How it stays fast (2M points at 1024x512 in a few tens of ms on 2 CPU cores):

1. one (3, 3) x (3, N) product maps world points to homogeneous pixels ``(u*z, v*z, z)`` (``K`` folded into
   the extrinsics), in float32, written as three contiguous rows;
2. the frustum and depth range are culled on those rows; everything after runs on the kept points only
   (points go through in chunks of 256k so the temporaries stay in cache); a caller that knows where the
   visible points lie (``pc2d.render.cull``) passes ``ranges`` of the array to read, and nothing else is read
   (nor compacted: the few culled points of such ranges get the empty key, which the min-scatter ignores);
3. one ``scatter_reduce_(..., "amin")`` on an int64 key per point that packs the depth in the high bits and the
   point index in the low bits. A positive float32's bit pattern orders like the float, so the key is exact:
   the winner's depth and index come back from the same reduction, with no quantisation and no second pass;
4. a point of size k covers a k x k block of pixels. The block's top-left ("base") pixel of each point is
   scattered once, then a k x k sliding minimum over the key image spreads every point over its block
   (min over the window of per-pixel minima = min over all the points covering the pixel), instead of k*k
   scatters per point.

Pixel convention: pixel (x, y) covers [x, x+1) x [y, y+1) in continuous coordinates. A size-k point at
(u, v) covers the pixels whose centres lie in the k x k square centred on it: x from floor(u - (k-1)/2) to
that + k - 1 (k = 1: just floor(u)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pc2d.views.camera import Camera

EMPTY_KEY = torch.iinfo(torch.int64).max
CHUNK = 1 << 18  # points per pass, so that a pass's temporaries (a few MB) stay in cache


@dataclass
class Render:
    """What the renderer sees per pixel: ``index`` (H, W) int64 into the points (-1 empty), ``depth`` (H, W)
    float32 camera depth (inf empty), on the points' device."""

    index: torch.Tensor
    depth: torch.Tensor

    @property
    def mask(self) -> torch.Tensor:
        """(H, W) bool: pixels that show a point."""
        return self.index >= 0

    def coverage(self) -> float:
        """Fraction of non-empty pixels."""
        return float(self.mask.float().mean())


def projection_tensor(camera: Camera, device: torch.device | str) -> torch.Tensor:
    """(3, 4) float32 ``K @ [R | t]`` on ``device`` (composed in float64, then cast once)."""
    return torch.as_tensor(camera.projection_matrix(), dtype=torch.float32, device=device)


def project(points: torch.Tensor, camera: Camera, device: torch.device | str | None = None
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World points (N, 3) -> continuous pixel coordinates ``u``, ``v`` and camera depth, each (N,) float32.

    The renderer's own mapping (same rounding), for back-projection: pixel = (floor(u), floor(v)).
    """
    device = points.device if device is None else torch.device(device)
    h = homogeneous(points.to(device=device, dtype=torch.float32), projection_tensor(camera, device))
    z = h[2]
    return h[0] / z, h[1] / z, z


def homogeneous(points: torch.Tensor, P: torch.Tensor) -> torch.Tensor:
    """(3, N) rows ``u*z, v*z, z`` = P[:, :3] @ points.T + P[:, 3] in one BLAS call."""
    return torch.addmm(P[:, 3:], P[:, :3], points.T)


def pixel_test(h: torch.Tensor, shift: float, width: int, height: int, near: float, far: float
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pixel column ``floor(u + shift)`` and row ``floor(v + shift)`` (int32) of homogeneous points ``h`` (3, N),
    and ``out`` (int32), negative unless the depth is in ``[near, far]`` and the pixel in the image.

    Every test is a sign bit (of ``z - near``, ``far - z``, the column, ``width - 1`` minus it, and the same for
    rows), OR-ed in int32 and read once: bool comparisons of floats would cost as much as the rest of the
    pass. Points must be finite; where ``out`` is negative, the pixel may be any integer.
    """
    z = h[2]
    col = (h[0] / z).add_(shift).floor_().to(torch.int32)
    row = (h[1] / z).add_(shift).floor_().to(torch.int32)
    out = (z - near).view(torch.int32).bitwise_or_((far - z).view(torch.int32))
    out.bitwise_or_(col).bitwise_or_((width - 1) - col).bitwise_or_(row).bitwise_or_((height - 1) - row)
    return col, row, out


@torch.inference_mode()
def render(points: torch.Tensor, camera: Camera, point_size: int = 2, near: float = 0.1,
           far: float = 100.0, ranges: torch.Tensor | None = None, ids: torch.Tensor | None = None) -> Render:
    """Render ``points`` (N, 3) float32 world coordinates: nearest point per pixel within [near, far] m.

    ``ranges`` (R, 2) ``[start, stop)`` rows, when given, restrict the render to those slices of ``points``
    (a culled superset of what the camera sees). ``ids`` (N,) int64 in [0, N), when given, name the points
    (e.g. their scene indices when ``points`` is a reordered copy): the Render's ``index`` holds them instead
    of positions, and of two points at exactly the same depth the lower id wins (default: the lower
    position), so a reordered, culled render equals the render of the original array.
    """
    if point_size < 1:
        raise ValueError(f"point_size must be >= 1, got {point_size}")
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    if points.shape[0] >= 2**31:
        raise ValueError("render: at most 2**31 - 1 points per call")
    keys = _base_keys(points, camera, point_size, near, far, ranges, ids)
    keys = _spread(keys, point_size)
    return _decode(keys, _index_bits(points.shape[0]))


def chunk_bounds(num_points: int, ranges: torch.Tensor | None = None, size: int | None = None
                 ) -> list[tuple[int, int]]:
    """``[start, stop)`` pieces of at most ``size`` (default ``CHUNK``) points covering ``ranges`` ((R, 2) rows;
    None = all ``num_points``), in order: the passes of a kernel whose temporaries should stay in cache."""
    size = CHUNK if size is None else size
    spans = [(0, num_points)] if ranges is None else ranges.tolist()
    return [(s, min(s + size, e)) for a, e in spans for s in range(a, e, size)]


def _index_bits(n: int) -> int:
    return max(1, int(n).bit_length())


def _base_keys(points: torch.Tensor, camera: Camera, k: int, near: float, far: float,
               ranges: torch.Tensor | None, ids: torch.Tensor | None) -> torch.Tensor:
    """(H + k - 1, W + k - 1) int64 min key of the points whose k x k block starts at each pixel.

    The canvas has k - 1 extra rows/columns above and left so that blocks partly outside the image keep the
    part that falls inside; ``_spread`` then crops back to H x W. Points go through in chunks of ``CHUNK`` so
    that the temporaries stay in cache (8M points: 1M-point chunks 1.7x faster than one pass; 256k chunks
    another 1.15x on the culled views of a 10M-point scene).
    """
    W, H, pad = camera.width, camera.height, k - 1
    P = projection_tensor(camera, points.device)
    bits = _index_bits(points.shape[0])
    canvas = torch.full(((H + pad) * (W + pad),), EMPTY_KEY, dtype=torch.int64, device=points.device)
    for start, stop in chunk_bounds(points.shape[0], ranges):
        chunk = points[start:stop].to(torch.float32)
        chunk_ids = None if ids is None else ids[start:stop]
        pixel, key = _chunk_keys(chunk, chunk_ids, start, bits, P, W, H, pad, near, far, compact=ranges is None)
        canvas.scatter_reduce_(0, pixel, key, reduce="amin", include_self=True)
    return canvas.view(H + pad, W + pad)


def _chunk_keys(points: torch.Tensor, ids: torch.Tensor | None, start: int, bits: int, P: torch.Tensor, W: int,
                H: int, pad: int, near: float, far: float, compact: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Canvas pixel and key (depth bits << ``bits`` | point id: ``ids``, or the global position) of a chunk's
    points.

    With ``compact``, of its drawn points only. Without, of all of them, the others with the key ``EMPTY_KEY``
    (a no-op for the min-scatter): for ranges the caller has already culled to the view (mostly drawn points)
    that costs less than compacting (10M-point scene: 10% faster); for a whole scene it costs more.
    """
    h = homogeneous(points, P)
    z = h[2]
    # canvas column = floor(u - (k-1)/2) + (k-1), inside the canvas iff in [0, W + pad); the same for rows
    col, row, out = pixel_test(h, 0.5 * pad, W + pad, H + pad, near, far)
    if compact:
        idx = torch.nonzero(out >= 0).squeeze(1)
        col, row, z = col.index_select(0, idx), row.index_select(0, idx), z.index_select(0, idx)
        index = idx.add_(start) if ids is None else ids.index_select(0, idx)
    else:
        index = torch.arange(start, start + points.shape[0], device=points.device) if ids is None else ids
        col.clamp_(0, W + pad - 1)  # any pixel for the points not drawn: their key is EMPTY_KEY
        row.clamp_(0, H + pad - 1)
    pixel = row.mul_(W + pad).add_(col).to(torch.int64)
    key = z.view(torch.int32).to(torch.int64).bitwise_left_shift_(bits).bitwise_or_(index)
    if not compact:
        key.bitwise_or_(out.bitwise_right_shift_(31).to(torch.int64)).bitwise_and_(EMPTY_KEY)  # -1 | k & max
    return pixel, key


def _spread(keys: torch.Tensor, k: int) -> torch.Tensor:
    """Sliding k x k minimum toward the bottom-right: pixel (y, x) takes the min over bases (y-k+1..y, x-k+1..x).

    Separable (rows then columns), done with shifted ``torch.minimum`` so it works on int64 keys, any device.
    """
    if k == 1:
        return keys
    for dim in (1, 0):
        out = keys.clone()
        n = keys.shape[dim]
        for s in range(1, k):
            torch.minimum(out.narrow(dim, s, n - s), keys.narrow(dim, 0, n - s), out=out.narrow(dim, s, n - s))
        keys = out
    return keys.narrow(0, k - 1, keys.shape[0] - k + 1).narrow(1, k - 1, keys.shape[1] - k + 1)


def _decode(keys: torch.Tensor, bits: int) -> Render:
    """Split keys into the point index (low bits) and the float32 depth (high bits); empty -> (-1, inf)."""
    empty = keys == EMPTY_KEY
    index = (keys & ((1 << bits) - 1)).masked_fill_(empty, -1)
    depth = (keys >> bits).to(torch.int32).view(torch.float32).masked_fill_(empty, float("inf"))
    return Render(index=index.contiguous(), depth=depth.contiguous())


def to_tensor(array: np.ndarray, device: torch.device | str = "cpu") -> torch.Tensor:
    """A float32 (N, 3) tensor of points on ``device`` (one copy from a memory map)."""
    return torch.as_tensor(np.ascontiguousarray(array, dtype=np.float32), device=device)
