"""A cheap surface mesh of a scene for the occlusion test, and its ray-cast depth maps (Open3D).

The paper ray-casts NKSR meshes. Poisson takes ~24 s on 300k points and ball pivoting far longer, so here the
surface is a *surfel mesh*: one square (two triangles) per occupied voxel, centred on the voxel's mean point and
lying in the plane of its mean normal, with a half-size of ``splat`` voxels so that neighbouring squares
overlap and leave no cracks. It is built in one vectorised pass (under a second for 2M points, plus ~1 s for
Open3D's BVH, once per scene), it is exact on planes seen at grazing angles (where voxel cubes would stick out
by their height), and it is cached per scene as two ``.npy`` arrays. A 512x256 depth map then costs ~30 ms of
one core.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from pc2d.fusion.backproject import pixel_centres
from pc2d.io import write_json, write_npy


def voxel_means(points: np.ndarray, normals: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean point and normalised mean normal of every occupied voxel."""
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(0)
    span = keys.max(0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    centres = _sums(inverse, points, len(counts)) / counts[:, None]
    mean_n = _sums(inverse, normals, len(counts))
    norm = np.linalg.norm(mean_n, axis=1, keepdims=True)
    mean_n = np.where(norm > 1e-6, mean_n / np.maximum(norm, 1e-12), [0.0, 0.0, 1.0])
    return centres.astype(np.float32), mean_n.astype(np.float32)


def _sums(groups: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Per-group sums of the rows of ``values`` (bincount per column: much faster than ``np.add.at``)."""
    return np.stack([np.bincount(groups, weights=values[:, j], minlength=n) for j in range(values.shape[1])], 1)


def surfel_mesh(centres: np.ndarray, normals: np.ndarray, half_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Squares of half-size ``half_size`` centred on ``centres``, perpendicular to ``normals``.

    Returns vertices (4M, 3) float32 and triangles (2M, 3) uint32.
    """
    helper = np.where(np.abs(normals[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    a = np.cross(normals, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(normals, a)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32) * half_size
    verts = centres[:, None, :] + corners[None, :, 0, None] * a[:, None, :] + corners[None, :, 1, None] * b[:, None, :]
    base = (np.arange(len(centres), dtype=np.uint32) * 4)[:, None, None]
    tris = base + np.array([[[0, 1, 2], [0, 2, 3]]], np.uint32)
    return verts.reshape(-1, 3).astype(np.float32), tris.reshape(-1, 3)


def scene_normals(points: np.ndarray, normals: np.ndarray | None) -> np.ndarray:
    """The scene's normals, or Open3D estimates when the scene folder has none."""
    if normals is not None:
        return np.asarray(normals, np.float32)
    import open3d as o3d

    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.asarray(points, np.float32)))
    pcd.estimate_normals(max_nn=16)
    return pcd.point.normals.numpy().astype(np.float32)


def load_or_build_mesh(cache_dir: Path | None, points: np.ndarray, normals: np.ndarray | None,
                       voxel: float, splat: float) -> tuple[np.ndarray, np.ndarray]:
    """The scene's surfel mesh, read from ``cache_dir`` when it was built with the same settings."""
    params = {"kind": "surfel", "voxel": float(voxel), "splat": float(splat), "num_points": int(len(points))}
    if cache_dir is not None:
        info = cache_dir / "mesh.json"
        if info.exists() and json.loads(info.read_text()) == params:
            return np.load(cache_dir / "mesh_vertices.npy"), np.load(cache_dir / "mesh_triangles.npy")
    centres, mean_n = voxel_means(np.asarray(points, np.float32), scene_normals(points, normals), voxel)
    verts, tris = surfel_mesh(centres, mean_n, splat * voxel)
    if cache_dir is not None:
        write_npy(cache_dir / "mesh_vertices.npy", verts)
        write_npy(cache_dir / "mesh_triangles.npy", tris)
        write_json(cache_dir / "mesh.json", params)
    return verts, tris


class MeshDepth:
    """Depth maps of a triangle mesh by ray casting the pinhole ray grid of a camera."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray):
        import open3d as o3d

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        if len(triangles):
            self.scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
                                     o3d.core.Tensor(np.ascontiguousarray(triangles, np.uint32)))
            # Open3D builds the BVH lazily on the first cast: build it now, once per scene, not in a view
            self.scene.cast_rays(o3d.core.Tensor(np.array([[0, 0, 0, 0, 0, 1]], np.float32)))
        self._grids: dict[tuple, Tensor] = {}

    def depth(self, K: Tensor, world_to_cam: Tensor, width: int, height: int,
              pixels: Tensor | None = None, reach: Tensor | None = None) -> Tensor:
        """(H, W) float32 camera depth (z) of the first surface hit per pixel centre; inf where none.

        With ``pixels`` (flat indices row * width + col, repeats allowed) and ``reach`` ((P,) depths paired with
        them), rays are cast only where a point may be hidden: through the pixels whose first surface is nearer
        than the largest reach of their entries (the same rays, so the same depths); the others stay inf.
        Embree's any-hit query (cheaper than a closest hit) finds those pixels first. The occlusion test asks
        only whether ``z - delta`` is nearer than the surface, so with ``reach = z - delta`` it keeps the same
        points (to float rounding at the reach); on a 10M-point scene about a sixth of the pixels are cast, and
        the map costs a quarter to 45 % less (`benchmarks/results/pseudo_label_avx512_epyc.json`).
        """
        key = (tuple(K.reshape(-1).tolist()), width, height)
        if key not in self._grids:
            self._grids[key] = pixel_centres(K.double().cpu(), width, height).float()
        w2c = world_to_cam.double().cpu()
        R, t = w2c[:3, :3], w2c[:3, 3]
        origin = (-R.T @ t).float()
        depth = torch.full((width * height,), float("inf"))
        far = None
        if pixels is None:
            cast = torch.arange(width * height)
        else:
            far = torch.full((width * height,), -float("inf")).scatter_reduce_(0, pixels.cpu(), reach.float().cpu(),
                                                                              "amax")
            cast = torch.nonzero(far > 0).squeeze(1)  # a reach <= 0 is nearer than any surface: nothing to cast
        # only the cast rays are built: R^T d for each pixel's camera direction, still z_cam = 1 per unit t
        rays = torch.empty(len(cast), 6)
        rays[:, :3] = origin
        torch.mm(self._grids[key].index_select(0, cast), R.float(), out=rays[:, 3:])
        if far is not None:
            hit = self._hits_before(rays, far.index_select(0, cast))
            cast, rays = cast[hit], rays[hit]
        depth.index_copy_(0, cast, self._cast(rays))
        return depth.view(height, width).to(K.device)

    def _hits_before(self, rays: Tensor, far: Tensor) -> Tensor:
        """(R,) bool: whether each ray meets a surface at a ``t`` in ``[0, far]`` (``far`` > 0, per ray).

        Open3D's occlusion query takes one ``tfar`` for all rays, so each direction is scaled by its ``far``
        and the query asks for ``t`` in ``[0, 1]``."""
        scaled = rays.clone()
        scaled[:, 3:] *= far[:, None]
        hit = self.scene.test_occlusions(self._o3d.core.Tensor(scaled.numpy()), tnear=0.0, tfar=1.0)
        return torch.from_numpy(hit.numpy()).bool()

    def _cast(self, rays: Tensor) -> Tensor:
        """(R,) distance along each (origin, direction) ray to the first hit (inf: none)."""
        t_hit = self.scene.cast_rays(self._o3d.core.Tensor(rays.numpy()))["t_hit"].numpy()
        return torch.from_numpy(t_hit)
