"""The ground plane under the sensor, from the scan alone: the sensor's mounting height for a new LiDAR.

SemanticKITTI's HDL-64 sits 1.73 m above the road and the virtual cameras are placed from that height; a user's
sensor can be anywhere. Per scan (in its sensor frame, z up) the ground is the densest height layer of the points
2-20 m around the sensor, refined by a least-squares plane ``z = a x + b y + c`` through the points near it (so a
sloped road is followed); the sensor height is the distance from the sensor to that plane. Registration also
uses the plane: ``above_ground`` drops the ground points, whose ring pattern pins scan-to-map ICP to zero motion
on flat synthetic roads.
"""

from __future__ import annotations

import numpy as np

RING = (2.0, 20.0)  # horizontal distances (m) whose points find the ground
BIN = 0.05  # height histogram bin (m)
BAND = 0.1  # points within this of the densest layer seed the plane fit (m)
INLIER = 0.05  # residual of the refit (m)
MIN_SPREAD = 1.0  # m: standard deviation of the fit points across their narrowest horizontal direction
MAX_SLOPE = 0.5  # steeper "planes" (27 deg) are walls or clutter, not ground


def ground_plane(xyz: np.ndarray) -> np.ndarray | None:
    """(a, b, c) of the ground plane ``z = a x + b y + c`` of one scan in its sensor frame; None without ground."""
    xyz = np.asarray(xyz, dtype=np.float64)
    r = np.hypot(xyz[:, 0], xyz[:, 1])
    near = xyz[(r >= RING[0]) & (r <= RING[1]) & (xyz[:, 2] < 0)]
    if len(near) < 50:
        return None
    z = near[:, 2]
    hist, edges = np.histogram(z, bins=max(1, int(np.ceil((z.max() - z.min()) / BIN))))
    layer = edges[np.argmax(hist)] + BIN / 2
    plane = _fit(near[np.abs(z - layer) < BAND])
    if plane is None:
        return None
    refit = _fit(near[np.abs(_residual(near, plane)) < INLIER])
    plane = plane if refit is None else refit
    return plane if np.hypot(plane[0], plane[1]) <= MAX_SLOPE else None


def _fit(points: np.ndarray) -> np.ndarray | None:
    """Least-squares plane through at least 20 points spread in both horizontal directions (a wall's band of
    points at one height is a line, not a ground)."""
    if len(points) < 20 or np.linalg.svd(points[:, :2] - points[:, :2].mean(0), compute_uv=False)[-1] < \
            MIN_SPREAD * np.sqrt(len(points)):
        return None
    A = np.c_[points[:, :2], np.ones(len(points))]
    return np.linalg.lstsq(A, points[:, 2], rcond=None)[0]


def _residual(xyz: np.ndarray, plane: np.ndarray) -> np.ndarray:
    return xyz[:, 2] - (xyz[:, 0] * plane[0] + xyz[:, 1] * plane[1] + plane[2])


def sensor_height(xyz: np.ndarray) -> float | None:
    """Distance (m) from the sensor (the origin) to the scan's ground plane; None without ground."""
    plane = ground_plane(xyz)
    if plane is None:
        return None
    return float(-plane[2] / np.sqrt(plane[0] ** 2 + plane[1] ** 2 + 1.0))


def trajectory_sensor_height(scans: list[np.ndarray]) -> float | None:
    """Median sensor height over scans (each in its own sensor frame); None when no scan shows ground."""
    heights = [h for h in (sensor_height(s) for s in scans) if h is not None and h > 0]
    return float(np.median(heights)) if heights else None


def above_ground(xyz: np.ndarray, clearance: float = 1.0) -> np.ndarray:
    """(N,) bool: the points more than ``clearance`` above the scan's ground plane (all of them without ground).

    1 m also leaves out kerbs, lawns and low hedges, flat layers that pin ICP the way the road does: on 30- and
    60-scan sequences of the demo world the translation drift was 0.25-0.65 % with 1 m, 0.26-1.7 % with 0.5 m.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    plane = ground_plane(xyz)
    if plane is None:
        return np.ones(len(xyz), dtype=bool)
    return _residual(xyz, plane) > clearance
