"""Virtual camera placement (paper §3.1 VCP): the four pose families anchored on the LiDAR sensor poses.

- ``car``: a road user's view at about car height, heading along the trajectory, random yaw and offset;
- ``conic``: on the base circle of a downward-pointing cone whose apex is the sensor, looking at the apex
  (a drone / lamp-post view);
- ``top``: above the sensor looking straight down, random roll, extra altitude and offset (bird's eye);
- ``bottom``: below the ground looking straight up, same randomisation (the ground without occluders).

Beyond the paper, for training views only (their anchor is a labelled point): ``object_camera`` looks at a
point of a thing (a car, a cyclist) from a few metres on the side the LiDAR saw it from (``object_*`` ranges),
so that small and rare objects fill more than a handful of pixels (``pc2d_datasets.config.ObjectViews``).

The authors publish only the random ranges (yaw 30 deg, roll 180 deg, altitude 10 m train / 15 m inference,
offset 1 m); base heights, the cone and the FOV are this project's choices, all in ``PlacementConfig``.
The scene frame's z axis is up. The heading of a pose is its x axis (SemanticKITTI-like frames) or its y axis
(nuScenes LiDAR frames); ``heading_axis="auto"`` picks the one the trajectory moves along.

Determinism: the camera of view ``index`` of family ``family`` in scene ``scene`` comes from a numpy Generator
seeded with (seed, crc32(scene), family, index) only, so any subset of views can be regenerated alone.
Anchor poses are stratified along the trajectory: view j of ``count`` uses a pose drawn in the j-th of
``count`` equal slices of the scan list, so views cover the whole scene.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pc2d.errors import ConfigError
from pc2d.views.camera import DEFAULT_HEIGHT, DEFAULT_HFOV_DEG, DEFAULT_WIDTH, Camera, look_at, pinhole

FAMILIES = ("car", "conic", "top", "bottom")
UP = np.array([0.0, 0.0, 1.0])


@dataclass
class PlacementConfig:
    """Camera intrinsics, views per family and every random range of the four families (metres, degrees)."""

    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    hfov_deg: float = DEFAULT_HFOV_DEG
    # views per scene and family (authors' generation config: train 80/20/20/80 car/top/bottom/conic)
    counts: dict[str, int] = field(default_factory=lambda: {"car": 80, "conic": 80, "top": 20, "bottom": 20})
    heading_axis: str = "auto"  # auto | x | y
    sensor_height: float = 1.73  # sensor above the ground (SemanticKITTI 1.73 m, nuScenes 1.84 m)
    # car
    car_height: float = 1.6  # camera above the ground
    car_yaw_deg: float = 30.0  # uniform in [-yaw, yaw] around the heading
    car_pitch_deg: tuple[float, float] = (-12.0, -4.0)  # look slightly down (negative = down)
    car_offset: float = 1.0  # uniform in a horizontal disc of this radius
    # conic: camera on the base circle of a downward-pointing cone (apex at the sensor, base above it)
    conic_height: tuple[float, float] = (6.0, 14.0)  # base circle above the sensor
    conic_half_angle_deg: tuple[float, float] = (30.0, 55.0)  # from the vertical
    # top / bottom
    top_height: float = 12.0  # above the sensor
    top_altitude: float = 10.0  # extra altitude, uniform in [0, altitude] (15 m at inference)
    top_roll_deg: float = 180.0
    top_offset: float = 1.0
    bottom_depth: float = 4.0  # below the ground
    bottom_altitude: float = 10.0
    bottom_roll_deg: float = 180.0
    bottom_offset: float = 1.0
    # object views (training only, beyond the paper): the camera on a horizontal circle of this radius around
    # the target point, this high above the ground of the nearest sensor pose, turned at most object_yaw_deg
    # from the direction target -> that pose (the side the LiDAR saw, so no wall stands between)
    object_distance: tuple[float, float] = (5.0, 15.0)
    object_height: tuple[float, float] = (1.5, 4.0)
    object_yaw_deg: float = 45.0

    def __post_init__(self) -> None:
        unknown = set(self.counts) - set(FAMILIES)
        if unknown:
            raise ConfigError(f"unknown camera families {sorted(unknown)}; known: {', '.join(FAMILIES)}")
        if self.heading_axis not in ("auto", "x", "y"):
            raise ConfigError(f"heading_axis must be auto, x or y, got {self.heading_axis!r}")


def sample_cameras(sensor_poses: np.ndarray, family: str, count: int, cfg: PlacementConfig, seed: int = 0,
                   scene: str = "") -> list[Camera]:
    """``count`` cameras of one family around the trajectory ``sensor_poses`` (F, 4, 4), scan -> scene frame."""
    poses = np.asarray(sensor_poses, dtype=np.float64)
    headings = heading_vectors(poses, cfg.heading_axis)
    return [view_camera(poses, family, j, count, cfg, seed, scene, headings) for j in range(count)]


def view_camera(sensor_poses: np.ndarray, family: str, index: int, count: int, cfg: PlacementConfig,
                seed: int = 0, scene: str = "", headings: np.ndarray | None = None) -> Camera:
    """View ``index`` of a family: anchored on a random pose of slice ``index % count`` of the trajectory.

    ``count=1`` anchors on a uniformly random pose (on-the-fly datasets of any length).
    """
    check_family(family)
    poses = np.asarray(sensor_poses, dtype=np.float64)
    if headings is None:
        headings = heading_vectors(poses, cfg.heading_axis)
    rng = view_rng(seed, scene, family, index)
    pose = min(int((index % count + rng.random()) * len(poses) / count), len(poses) - 1)
    return camera_at(poses[pose, :3, 3], headings[pose], family, cfg, rng)


def sample_views(sensor_poses: np.ndarray, counts: dict[str, int] | None, cfg: PlacementConfig, seed: int = 0,
                 scene: str = "") -> list[tuple[str, Camera]]:
    """All views of a scene: ``counts`` (default ``cfg.counts``) per family, as (family, camera) in family order."""
    counts = cfg.counts if counts is None else counts
    return [(f, c) for f in FAMILIES for c in sample_cameras(sensor_poses, f, counts.get(f, 0), cfg, seed, scene)]


def scene_placement(meta: Mapping[str, Any]) -> dict[str, float]:
    """Placement settings a prepared scene recorded (``meta.json``): its sensor height above the ground, measured
    for a scan folder or the dataset's nominal one (``PrepareConfig.record_sensor_height``), so that car and
    bottom views sit at their heights above the scene's own ground."""
    height = meta.get("sensor_height")
    return {} if height is None else {"sensor_height": float(height)}


def view_rng(seed: int, scene: str, family: str, index: int) -> np.random.Generator:
    """The Generator of one view: a pure function of (seed, scene name, family, index)."""
    return np.random.default_rng([int(seed), zlib.crc32(scene.encode()), FAMILIES.index(family), int(index)])


def check_family(family: str) -> None:
    """Raise a clear error for an unknown family."""
    if family not in FAMILIES:
        raise ConfigError(f"unknown camera family {family!r}; choose one of {', '.join(FAMILIES)}")


def camera_at(sensor: np.ndarray, heading: np.ndarray, family: str, cfg: PlacementConfig,
              rng: np.random.Generator) -> Camera:
    """One camera of ``family`` anchored at the sensor position with a horizontal unit ``heading``."""
    check_family(family)
    K = pinhole(cfg.width, cfg.height, cfg.hfov_deg)
    ground = sensor[2] - cfg.sensor_height
    if family == "car":
        eye = _offset(sensor, cfg.car_offset, rng)
        eye[2] = ground + cfg.car_height
        yaw = np.radians(rng.uniform(-cfg.car_yaw_deg, cfg.car_yaw_deg))
        pitch = np.radians(rng.uniform(*cfg.car_pitch_deg))
        d = _rotate_z(heading, yaw) * np.cos(pitch) + UP * np.sin(pitch)
        T = look_at(eye, eye + d, UP)
    elif family == "conic":
        h = rng.uniform(*cfg.conic_height)
        r = h * np.tan(np.radians(rng.uniform(*cfg.conic_half_angle_deg)))
        az = rng.uniform(0.0, 2.0 * np.pi)
        eye = sensor + np.array([r * np.cos(az), r * np.sin(az), h])
        T = look_at(eye, sensor, UP if r > 1e-6 else heading)  # a zero half-angle looks straight down
    elif family == "top":
        eye = _offset(sensor, cfg.top_offset, rng)
        eye[2] = sensor[2] + cfg.top_height + rng.uniform(0.0, cfg.top_altitude)
        T = look_at(eye, eye - UP, _roll_up(heading, cfg.top_roll_deg, rng))
    else:
        eye = _offset(sensor, cfg.bottom_offset, rng)
        eye[2] = ground - cfg.bottom_depth - rng.uniform(0.0, cfg.bottom_altitude)
        T = look_at(eye, eye + UP, _roll_up(heading, cfg.bottom_roll_deg, rng))
    return Camera(K, T, cfg.width, cfg.height)


def object_camera(target: np.ndarray, sensor_poses: np.ndarray, cfg: PlacementConfig,
                  rng: np.random.Generator) -> Camera:
    """A camera looking at the scene point ``target`` from the side of its nearest sensor pose (object views)."""
    poses = np.asarray(sensor_poses, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    nearest = poses[int(np.argmin(np.linalg.norm(poses[:, :3, 3] - target, axis=1))), :3, 3]
    toward = nearest - target
    toward[2] = 0.0
    norm = np.linalg.norm(toward)
    toward = toward / norm if norm > 1e-6 else np.array([1.0, 0.0, 0.0])
    d = _rotate_z(toward, np.radians(rng.uniform(-cfg.object_yaw_deg, cfg.object_yaw_deg)))
    eye = target + d * rng.uniform(*cfg.object_distance)
    eye[2] = nearest[2] - cfg.sensor_height + rng.uniform(*cfg.object_height)
    K = pinhole(cfg.width, cfg.height, cfg.hfov_deg)
    return Camera(K, look_at(eye, target, UP), cfg.width, cfg.height)


def heading_vectors(poses: np.ndarray, axis: str = "auto") -> np.ndarray:
    """(F, 3) horizontal unit heading per pose: its x or y axis; ``auto`` takes the one the trajectory follows.

    With ``auto`` the axis (and its sign) is the one best aligned with the motion between consecutive poses;
    a trajectory that does not move keeps x. A pose whose axis is vertical falls back to the world x axis.
    """
    if axis == "auto":
        axis = _trajectory_axis(poses)
    sign = -1.0 if axis.startswith("-") else 1.0
    col = {"x": 0, "y": 1}[axis.lstrip("-")]
    h = sign * poses[:, :3, col].copy()
    h[:, 2] = 0.0
    n = np.linalg.norm(h, axis=1, keepdims=True)
    return np.where(n > 1e-6, h / np.maximum(n, 1e-12), np.array([1.0, 0.0, 0.0]))


def _trajectory_axis(poses: np.ndarray) -> str:
    """'x', '-x', 'y' or '-y': the pose axis that the motion between consecutive poses follows best."""
    if len(poses) < 2:
        return "x"
    motion = np.diff(poses[:, :3, 3], axis=0)
    moving = np.linalg.norm(motion[:, :2], axis=1) > 0.05
    if not moving.any():
        return "x"
    motion = motion[moving]
    along = {a: float(np.einsum("ij,ij->", motion, poses[1:][moving][:, :3, c])) for a, c in (("x", 0), ("y", 1))}
    best = max(along, key=lambda a: abs(along[a]))
    return best if along[best] >= 0 else f"-{best}"


def _offset(sensor: np.ndarray, radius: float, rng: np.random.Generator) -> np.ndarray:
    """The sensor position moved by a uniform random point of a horizontal disc of ``radius``."""
    r = radius * np.sqrt(rng.random())
    a = rng.uniform(0.0, 2.0 * np.pi)
    return sensor + np.array([r * np.cos(a), r * np.sin(a), 0.0])


def _rotate_z(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def _roll_up(heading: np.ndarray, roll_deg: float, rng: np.random.Generator) -> np.ndarray:
    """The image-up direction of a vertical camera: the heading turned by a uniform roll in [-roll, roll]."""
    return _rotate_z(heading, np.radians(rng.uniform(-roll_deg, roll_deg)))
