"""A small hand-made street scene (ground, a car-sized box, a pole) for the tests and ``benchmarks/render.py``.

Scene frame as ``pc2d prepare`` writes it: the first sensor pose is the origin, z up, the sensor 1.73 m above
a flat ground, the trajectory along +x (SemanticKITTI-like heading) or +y (``heading="y"``, nuScenes-like).
Raw labels are SemanticKITTI ids: road 40 (|lateral| < 4 m), sidewalk 48 (< 7 m), terrain 72, car 10, pole 80.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pc2d.scenes.scene import Scene, write_scene

SENSOR_HEIGHT = 1.73


def toy_arrays(spacing: float = 0.25, heading: str = "x", num_poses: int = 10,
               seed: int = 0) -> dict[str, np.ndarray]:
    """Scene arrays (points, intensity, labels, normals, poses, ...) of the toy street, ``write_scene`` ready."""
    rng = np.random.default_rng(seed)
    parts = [_ground(spacing), _box((10.0, 4.0), (4.0, 2.0, 1.5), spacing), _pole((15.0, -4.5), 0.15, 4.0, spacing)]
    pts, nrm, lab = (np.concatenate(p) for p in zip(*parts))
    pts[:, 2] -= SENSOR_HEIGHT
    poses = np.repeat(np.eye(4)[None], num_poses, axis=0)
    poses[:, 0, 3] = np.linspace(0.0, 18.0, num_poses)
    if heading == "y":  # nuScenes-like: the sensor's y axis points forward; rotate the world by +90 deg
        R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        pts, nrm = pts @ R.T, nrm @ R.T
        poses[:, :3, 3] = poses[:, :3, 3] @ R.T
    n = len(pts)
    scan = rng.integers(0, num_poses, n).astype(np.int32)
    return {
        "points": pts.astype(np.float32),
        "intensity": (0.2 + 0.6 * (lab == 48) + 0.1 * rng.random(n)).astype(np.float32),
        "labels": lab.astype(np.int32),
        "label_source": np.ones(n, np.uint8),
        "scan_index": scan,
        "point_index": np.arange(n, dtype=np.int32),
        "scan_sizes": np.bincount(scan, minlength=num_poses).astype(np.int64),
        "poses": poses,
        "normals": nrm.astype(np.float32),
    }


def write_toy_scene(root: str | Path, name: str = "toy", **kwargs: object) -> Scene:
    """Write the toy street as a prepared scene folder ``root/name``."""
    arrays = toy_arrays(**kwargs)  # type: ignore[arg-type]
    meta = {"dataset": "semantickitti", "name": name, "scans": [f"{i:06d}" for i in range(len(arrays["poses"]))]}
    return write_scene(Path(root) / name, arrays, meta)


def _grid(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    A, B = np.meshgrid(a, b, indexing="ij")
    return A.ravel(), B.ravel()


def _ground(s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y = _grid(np.arange(-20.0, 40.0, s), np.arange(-15.0, 15.0, s))
    pts = np.stack([x, y, np.zeros_like(x)], axis=1)
    lab = np.select([np.abs(y) < 4.0, np.abs(y) < 7.0], [40, 48], 72)
    return pts, np.tile([0.0, 0.0, 1.0], (len(x), 1)), lab


def _box(centre: tuple[float, float], size: tuple[float, float, float], s: float
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the four sides and the top of a box standing on the ground (label car)."""
    (cx, cy), (lx, ly, lz) = centre, size
    pts, nrm = [], []
    for axis, extent, other in ((0, lx, ly), (1, ly, lx)):
        u, z = _grid(np.arange(-other / 2, other / 2, s), np.arange(0.0, lz, s))
        for sign in (-1.0, 1.0):
            p = np.zeros((len(u), 3))
            p[:, axis], p[:, 1 - axis], p[:, 2] = sign * extent / 2, u, z
            n = np.zeros((len(u), 3))
            n[:, axis] = sign
            pts.append(p)
            nrm.append(n)
    u, v = _grid(np.arange(-lx / 2, lx / 2, s), np.arange(-ly / 2, ly / 2, s))
    pts.append(np.stack([u, v, np.full_like(u, lz)], axis=1))
    nrm.append(np.tile([0.0, 0.0, 1.0], (len(u), 1)))
    p = np.concatenate(pts) + [cx, cy, 0.0]
    return p, np.concatenate(nrm), np.full(len(p), 10)


def _pole(centre: tuple[float, float], radius: float, height: float, s: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, z = _grid(np.arange(0.0, 2 * np.pi, s / radius / 2), np.arange(0.0, height, s / 2))
    n = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    p = n * radius + np.stack([np.full_like(a, centre[0]), np.full_like(a, centre[1]), z], axis=1)
    return p, n, np.full(len(p), 80)
