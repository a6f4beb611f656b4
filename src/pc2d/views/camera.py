"""Pinhole cameras in the OpenCV convention (x right, y down, z forward), world = the scene frame.

The paper renders 1024x512 views with a "standard field of view"; the authors' value is not published, so the
default here is a 90 deg horizontal FOV (``DEFAULT_HFOV_DEG``; about 53 deg vertical at 2:1), square pixels and
the principal point at the image centre.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

DEFAULT_WIDTH = 1024
DEFAULT_HEIGHT = 512
DEFAULT_HFOV_DEG = 90.0


@dataclass
class Camera:
    """A pinhole camera: intrinsics ``K`` (3, 3), extrinsics ``world_to_cam`` (4, 4), image size in pixels."""

    K: np.ndarray
    world_to_cam: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.world_to_cam = np.asarray(self.world_to_cam, dtype=np.float64).reshape(4, 4)
        self.width, self.height = int(self.width), int(self.height)

    @property
    def cam_to_world(self) -> np.ndarray:
        """(4, 4) camera pose in the world (the inverse of the extrinsics)."""
        return rigid_inverse(self.world_to_cam)

    @property
    def position(self) -> np.ndarray:
        """(3,) camera centre in the world."""
        return self.cam_to_world[:3, 3]

    def projection_matrix(self) -> np.ndarray:
        """(3, 4) ``K @ [R | t]``: world point -> homogeneous pixel (u*z, v*z, z) in one product."""
        return self.K @ self.world_to_cam[:3]

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> camera-frame points (N, 3)."""
        return transform_points(self.world_to_cam, points)

    def to_world(self, points_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) -> world points (N, 3)."""
        return transform_points(self.cam_to_world, points_cam)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (N, 3) -> continuous pixel coordinates ``u``, ``v`` and camera depth ``z`` (numpy)."""
        h = transform_points(self.world_to_cam, points) @ self.K.T
        z = h[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return h[:, 0] / z, h[:, 1] / z, z

    def to_dict(self) -> dict[str, Any]:
        """Plain lists for JSON manifests (``from_dict`` inverts it exactly)."""
        return {"width": self.width, "height": self.height, "K": self.K.tolist(),
                "world_to_cam": self.world_to_cam.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Camera":
        """Rebuild a camera written by ``to_dict``."""
        return cls(np.array(d["K"]), np.array(d["world_to_cam"]), d["width"], d["height"])


def pinhole(width: int, height: int, hfov_deg: float = DEFAULT_HFOV_DEG) -> np.ndarray:
    """(3, 3) intrinsics for a horizontal FOV, square pixels, principal point at the image centre."""
    if not 0.0 < hfov_deg < 180.0:
        raise ValueError(f"hfov_deg must be in (0, 180), got {hfov_deg}")
    f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(4, 4) world->camera for a camera at ``eye`` looking at ``target``; ``up`` sets the image's up (-y)."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = _unit(target - eye, "eye and target coincide")
    x = _unit(np.cross(z, up), "up is parallel to the viewing direction")
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z])
    T[:3, 3] = -T[:3, :3] @ eye
    return T


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (transpose of the rotation; exact, no general inversion)."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (N, 3) points."""
    points = np.asarray(points)
    return points @ T[:3, :3].T + T[:3, 3]


def _unit(v: np.ndarray, problem: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError(f"look_at: {problem}")
    return v / n
