"""Triangle meshes with per-triangle attributes, and the primitives the world is built from.

A ``Mesh`` holds vertices and triangles plus, per triangle, the world class, the instance id, the LiDAR
reflectivity and the camera colour. Primitives are built in an object's local frame (x forward, y left, z up)
and placed with ``transform``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Mesh:
    """Triangles with per-triangle class, instance, reflectivity and colour."""

    vertices: np.ndarray  # (V, 3) float64
    triangles: np.ndarray  # (T, 3) int64
    cls: np.ndarray  # (T,) int64 world class id
    instance: np.ndarray  # (T,) int64, 0 for stuff
    reflectivity: np.ndarray  # (T,) float32 in [0, 1]
    colour: np.ndarray  # (T, 3) uint8

    @property
    def num_triangles(self) -> int:
        return len(self.triangles)

    def transform(self, T: np.ndarray) -> "Mesh":
        """The mesh moved by the 4x4 rigid transform ``T``."""
        v = self.vertices @ T[:3, :3].T + T[:3, 3]
        return Mesh(v, self.triangles, self.cls, self.instance, self.reflectivity, self.colour)


def make(vertices: np.ndarray, triangles: np.ndarray, cls: int, instance: int = 0,
         reflectivity: float = 0.3, colour: tuple[int, int, int] | np.ndarray = (128, 128, 128)) -> Mesh:
    """A mesh whose triangles all share one class, instance, reflectivity and colour."""
    t = len(triangles)
    return Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(triangles, dtype=np.int64),
                np.full(t, cls, np.int64), np.full(t, instance, np.int64),
                np.full(t, reflectivity, np.float32), np.tile(np.asarray(colour, np.uint8), (t, 1)))


def concat(meshes: list[Mesh]) -> Mesh:
    """One mesh made of all ``meshes`` (triangle order kept)."""
    meshes = [m for m in meshes if m.num_triangles]
    if not meshes:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64),
                    np.zeros(0, np.float32), np.zeros((0, 3), np.uint8))
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(np.concatenate([m.vertices for m in meshes]),
                np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]),
                np.concatenate([m.cls for m in meshes]), np.concatenate([m.instance for m in meshes]),
                np.concatenate([m.reflectivity for m in meshes]), np.concatenate([m.colour for m in meshes]))


def pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """4x4 transform: rotation ``yaw`` (rad) about z after nose-up ``pitch`` about y, then translation."""
    c, s = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    T[:3, 3] = (x, y, z)
    return T


_BOX_TRIS = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def box_vertices(center: tuple[float, float, float], size: tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box (bottom face first, counter-clockwise)."""
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    sx, sy = np.array([-1, 1, 1, -1]), np.array([-1, -1, 1, 1])
    bottom = np.stack([sx, sy, -np.ones(4)], 1)
    top = np.stack([sx, sy, np.ones(4)], 1)
    return c + np.concatenate([bottom, top]) * h


def box(center, size, cls: int, **kw) -> Mesh:
    """An axis-aligned box (12 triangles)."""
    return make(box_vertices(center, size), _BOX_TRIS, cls, **kw)


def cylinder(center, radius: float, height: float, cls: int, segments: int = 10, axis: str = "z",
             radius_top: float | None = None, **kw) -> Mesh:
    """A closed cylinder (or cone frustum, ``radius_top``) standing on ``center`` (axis z), or lying along x / y
    (centered on ``center``), with ``segments`` sides."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], 1)
    top = ring * (radius if radius_top is None else radius_top)
    ring = ring * radius
    if axis == "z":
        lo = np.column_stack([ring, np.zeros(segments)])
        hi = np.column_stack([top, np.full(segments, height)])
    else:
        lo = np.column_stack([ring[:, 0], np.full(segments, -height / 2), ring[:, 1]])
        hi = np.column_stack([ring[:, 0], np.full(segments, height / 2), ring[:, 1]])
        if axis == "x":
            lo, hi = lo[:, [1, 0, 2]], hi[:, [1, 0, 2]]
    n = segments
    i = np.arange(n)
    j = (i + 1) % n
    side = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    caps = np.concatenate([np.stack([np.full(n - 2, 0), i[2:], i[1:-1]], 1),
                           np.stack([np.full(n - 2, n), n + i[1:-1], n + i[2:]], 1)])
    v = np.concatenate([lo, hi]) + np.asarray(center, float)
    return make(v, np.concatenate([side, caps]), cls, **kw)


def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere subdivided once (42 vertices, 80 triangles)."""
    p = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(edges, axis=0, return_inverse=True)
    mid = len(v) + inv.reshape(3, -1).T  # midpoint vertex of edges (01, 12, 20) per face
    v = np.concatenate([v, (v[uniq[:, 0]] + v[uniq[:, 1]]) / 2])
    a, b, c = f.T
    m01, m12, m20 = mid.T
    f = np.concatenate([np.stack([a, m01, m20], 1), np.stack([b, m12, m01], 1), np.stack([c, m20, m12], 1),
                        np.stack([m01, m12, m20], 1)])
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


_SPHERE_V, _SPHERE_F = _icosphere()


def blob(center, radii, cls: int, rng: np.random.Generator | None = None, jitter: float = 0.0, **kw) -> Mesh:
    """An ellipsoid (icosphere scaled by ``radii``), its vertices pushed in/out by up to ``jitter`` (fraction)."""
    scale = np.ones(len(_SPHERE_V)) if rng is None or jitter == 0 else 1 + rng.uniform(-jitter, jitter, len(_SPHERE_V))
    v = _SPHERE_V * scale[:, None] * np.asarray(radii, float) + np.asarray(center, float)
    return make(v, _SPHERE_F, cls, **kw)


def quad(corners: np.ndarray, cls: int, **kw) -> Mesh:
    """A planar quad from 4 corners in order (2 triangles)."""
    return make(corners, np.array([[0, 1, 2], [0, 2, 3]]), cls, **kw)


def grid_strip(left: np.ndarray, right: np.ndarray, cls: int, **kw) -> Mesh:
    """A triangle strip between two polylines of equal length (M, 3): 2 (M - 1) triangles."""
    m = len(left)
    i = np.arange(m - 1)
    tris = np.concatenate([np.stack([i, m + i, m + i + 1], 1), np.stack([i, m + i + 1, i + 1], 1)])
    return make(np.concatenate([left, right]), tris, cls, **kw)
