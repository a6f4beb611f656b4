"""Surface normals with Open3D, oriented toward the sensor that saw each point."""

from __future__ import annotations

import numpy as np

from pc2d.scenes.geometry import voxel_downsample


def estimate_normals(points: np.ndarray, knn: int = 30, radius: float | None = None) -> np.ndarray:
    """(N, 3) float32 unit normals (unoriented) by Open3D's tensor API (PCA over neighbours)."""
    import open3d as o3d

    if len(points) < 3:
        return np.zeros((len(points), 3), np.float32)
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32)))
    if radius:
        pcd.estimate_normals(max_nn=knn, radius=radius)
    else:
        pcd.estimate_normals(max_nn=knn)
    n = pcd.point.normals.numpy().astype(np.float32)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 0, n / np.maximum(norm, 1e-12), 0.0).astype(np.float32)


def orient_toward(normals: np.ndarray, points: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """Flip each normal whose direction points away from its sensor origin (vectorised sign flip)."""
    dot = np.einsum("ij,ij->i", normals, origins - points)
    return np.where((dot < 0)[:, None], -normals, normals).astype(np.float32)


def scene_normals(points: np.ndarray, origins: np.ndarray, knn: int, radius: float | None,
                  voxel: float) -> np.ndarray:
    """Normals of a scene, estimated on one point per ``voxel`` (0 = all), then oriented per point.

    Dense registered scenes repeat each surface many times; estimating on voxel representatives keeps the
    cost and memory of the neighbour search bounded while every point still gets its own orientation.
    """
    rep, inverse = voxel_downsample(points, voxel)
    normals = estimate_normals(points[rep], knn, radius)[inverse]
    return orient_toward(normals, points, origins)
