"""The world's own class list and its lookup tables to the raw label ids of each written format.

Every triangle of the world carries one *world class* (finer than any dataset: curb, soil, ridden bicycle ...).
Writing a format maps world classes to that format's raw ids through the arrays below (``raw_ids``), with a
second SemanticKITTI column for moving objects (moving-car 252 ... moving-other-vehicle 259).
"""

from __future__ import annotations

import numpy as np

# name, SemanticKITTI static, SemanticKITTI moving, nuScenes lidarseg, SynLiDAR, reflectivity, RGB colour.
# A rider takes its two-wheeler's nuScenes class (vehicle.bicycle 14, vehicle.motorcycle 21): nuScenes boxes a
# ridden bicycle or motorcycle with its rider and labels the points in the box by it (docs/paper-fidelity.md,
# "Data and scenes"); SemanticKITTI and SynLiDAR have bicyclist and motorcyclist classes of their own.
_TABLE: tuple[tuple[str, int, int, int, int, float, tuple[int, int, int]], ...] = (
    ("unlabelled", 0, 0, 0, 0, 0.0, (0, 0, 0)),
    ("road", 40, 40, 24, 8, 0.12, (78, 78, 82)),
    ("parking", 44, 44, 24, 10, 0.16, (98, 94, 92)),
    ("lane_marking", 60, 60, 24, 8, 0.85, (235, 235, 225)),
    ("sidewalk", 48, 48, 26, 9, 0.30, (170, 165, 158)),
    ("curb", 48, 48, 26, 9, 0.35, (190, 188, 180)),
    ("other_ground", 49, 49, 25, 11, 0.22, (140, 120, 110)),
    ("grass", 72, 72, 27, 22, 0.50, (96, 140, 60)),
    ("soil", 72, 72, 27, 22, 0.26, (120, 96, 70)),
    ("vegetation", 70, 70, 30, 20, 0.55, (52, 110, 40)),
    ("trunk", 71, 71, 30, 21, 0.30, (96, 70, 48)),
    ("building", 50, 50, 28, 18, 0.35, (176, 150, 130)),
    ("fence", 51, 51, 28, 26, 0.40, (150, 140, 120)),
    ("wall", 52, 52, 28, 19, 0.33, (160, 158, 150)),
    ("pole", 80, 80, 28, 24, 0.45, (120, 120, 125)),
    ("traffic_sign", 81, 81, 28, 23, 0.95, (220, 40, 40)),
    ("barrier", 52, 52, 9, 19, 0.55, (230, 230, 230)),
    ("traffic_cone", 99, 99, 12, 25, 0.80, (250, 110, 20)),
    ("other_object", 99, 99, 29, 27, 0.30, (70, 80, 70)),
    ("car", 10, 252, 17, 1, 0.40, (40, 60, 140)),
    ("truck", 18, 258, 23, 3, 0.40, (200, 200, 200)),
    ("bus", 13, 257, 16, 4, 0.45, (230, 190, 40)),
    ("other_vehicle", 20, 259, 18, 7, 0.40, (240, 160, 30)),
    ("motorcycle", 15, 15, 21, 6, 0.35, (30, 30, 30)),
    ("bicycle", 11, 11, 14, 5, 0.30, (160, 40, 40)),
    ("pedestrian", 30, 254, 2, 13, 0.25, (180, 70, 90)),
    ("bicyclist", 31, 253, 14, 16, 0.25, (200, 80, 120)),
    ("ridden_bicycle", 31, 253, 14, 16, 0.30, (160, 40, 40)),
    ("motorcyclist", 32, 255, 21, 17, 0.25, (60, 60, 90)),
    ("ridden_motorcycle", 32, 255, 21, 17, 0.35, (30, 30, 30)),
)

WORLD_CLASSES: tuple[str, ...] = tuple(row[0] for row in _TABLE)
ID = {name: i for i, name in enumerate(WORLD_CLASSES)}
REFLECTIVITY = np.array([row[5] for row in _TABLE], dtype=np.float32)
COLOURS = np.array([row[6] for row in _TABLE], dtype=np.uint8)

# (2, K) per format: row 0 static objects, row 1 moving objects (only SemanticKITTI distinguishes them)
_RAW = {
    "semantickitti": np.array([[r[1] for r in _TABLE], [r[2] for r in _TABLE]], dtype=np.int64),
    "nuscenes": np.array([[r[3] for r in _TABLE]] * 2, dtype=np.int64),
    "synlidar": np.array([[r[4] for r in _TABLE]] * 2, dtype=np.int64),
}


def raw_ids(fmt: str, world_class: np.ndarray, moving: np.ndarray | None = None) -> np.ndarray:
    """Raw label ids of ``fmt`` for world class ids (and a moving flag per element)."""
    table = _RAW[fmt]
    row = np.zeros(np.shape(world_class), dtype=np.int64) if moving is None else np.asarray(moving, dtype=np.int64)
    return table[row, np.asarray(world_class, dtype=np.int64)]
