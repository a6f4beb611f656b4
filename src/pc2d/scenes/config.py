"""The scene-preparation config: one dataclass, YAML presets under ``configs/scenes/``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from pc2d.datasets.nuscenes import CAMERAS
from pc2d.errors import ConfigError
from pc2d.formats import FORMATS


# Per-dataset crop defaults of the authors' release (docs/paper-fidelity.md, "Data and scenes"): a near cube of half-size
# radius_close (0 = none) and a far box [[xmin, xmax], [ymin, ymax], [zmin, zmax]], both in the sensor frame.
CROP_DEFAULTS: dict[str, tuple[float, list[list[float]]]] = {
    "semantickitti": (0.0, [[-1000.0, 1000.0], [-1000.0, 1000.0], [-2.2, 1000.0]]),
    "synlidar": (0.0, [[-1000.0, 1000.0], [-1000.0, 1000.0], [-2.2, 1000.0]]),
    "nuscenes": (2.0, [[-1000.0, 1000.0], [-1000.0, 1000.0], [-2.5, 1000.0]]),
    "folder": (0.0, [[-1000.0, 1000.0], [-1000.0, 1000.0], [-1000.0, 1000.0]]),  # unknown mount height: no crop
}


# Nominal LiDAR heights above the ground (SemanticKITTI's HDL-64 1.73 m, nuScenes' LIDAR_TOP 1.84 m)
SENSOR_HEIGHTS = {"semantickitti": 1.73, "nuscenes": 1.84}


@dataclass
class PrepareConfig:
    """How native scans become prepared scenes (``pc2d prepare``)."""

    dataset: str = "semantickitti"  # semantickitti | nuscenes | synlidar | folder
    root: str = ""  # dataset root (SemanticKITTI/SynLiDAR: holds sequences/; nuScenes: the devkit dataroot;
    # folder: the folder of scan files, pc2d.datasets.folder)
    out: str = ""  # output folder: one sub-folder per scene
    split: str = "all"  # train | val | test | all (the paper's splits, pc2d.datasets.splits)
    sequences: list[str] = field(default_factory=list)  # explicit sequences / nuScenes scene names (beat split)
    nuscenes_version: Optional[str] = None  # None = the single v1.0-* folder of root
    scans_per_scene: int = 60  # N consecutive scans per SemanticKITTI/SynLiDAR scene (paper §4.2)
    extension: int = 0  # E: extension scans looked for before and after the scene (0 = off)
    extension_step: int = 2  # f: every f-th scan of the extension ranges
    radius_close: Optional[float] = None  # None = the dataset's default (CROP_DEFAULTS)
    box_far: Optional[list[list[float]]] = None  # None = the dataset's default (CROP_DEFAULTS)
    equalise: bool = True  # histogram equalisation of intensities (docs/paper-fidelity.md)
    normals: bool = True
    normals_knn: int = 30  # neighbours of the Open3D normal estimate
    normals_radius: Optional[float] = None  # set: hybrid KNN+radius search
    normals_voxel: float = 0.05  # normals on one representative per voxel of this size (0 = every point)
    intensity_range: Optional[float] = None  # folder: the sensor's full intensity scale (None = guess 1/255/65535)
    poses_max_range: float = 100.0  # folder without poses: KISS-ICP's max range (m); its voxel = range / 100
    propagate_k: int = 5  # nuScenes: K of the nearest-neighbour majority vote (paper §4.2)
    # Record the dataset's nominal sensor height (SENSOR_HEIGHTS) in meta.json, where the virtual cameras read
    # it (pc2d.views.placement.scene_placement); scan folders always record the height they measure
    record_sensor_height: bool = False
    colourise: bool = False  # camera RGB per point (SemanticKITTI image_2, nuScenes colour_cameras), rare classes
    # nuScenes: camera channels in priority order, a point keeps the colour of the first that sees it (channels a
    # dataset lacks are skipped); the authors': the six, CAM_FRONT first
    colour_cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    colour_frame_margin: int = 80  # camera frames start-margin .. end+margin (docs/paper-fidelity.md, "Rare classes")
    colour_frame_step: int = 1  # use every k-th camera frame
    colour_depth_margin: float = 0.5  # visible if depth <= depth map + margin
    colour_max_depth: float = 50.0
    colour_point_size: int = 3  # splat size (pixels) of the depth map

    def __post_init__(self) -> None:
        """Refuse values that would otherwise crop every point, crash Open3D or loop forever, naming the key."""
        checks = [
            (self.dataset in FORMATS, "dataset", f"must be one of {', '.join(FORMATS)}"),
            (self.scans_per_scene >= 1, "scans_per_scene", "must be >= 1"),
            (self.extension >= 0, "extension", "must be >= 0"),
            (self.extension_step >= 1, "extension_step", "must be >= 1"),
            (self.radius_close is None or self.radius_close >= 0, "radius_close", "must be >= 0"),
            (self.normals_knn >= 3, "normals_knn", "must be >= 3 (a plane needs three neighbours)"),
            (self.normals_radius is None or self.normals_radius > 0, "normals_radius", "must be > 0"),
            (self.normals_voxel >= 0, "normals_voxel", "must be >= 0"),
            (self.propagate_k >= 1, "propagate_k", "must be >= 1"),
            (self.colour_frame_margin >= 0, "colour_frame_margin", "must be >= 0"),
            (self.colour_frame_step >= 1, "colour_frame_step", "must be >= 1"),
            (self.colour_depth_margin >= 0, "colour_depth_margin", "must be >= 0"),
            (self.colour_max_depth > 0, "colour_max_depth", "must be > 0"),
            (self.colour_point_size >= 1, "colour_point_size", "must be >= 1"),
            (bool(self.colour_cameras) and len(set(self.colour_cameras)) == len(self.colour_cameras)
             and set(self.colour_cameras) <= set(CAMERAS), "colour_cameras",
             f"must be distinct nuScenes cameras ({', '.join(CAMERAS)}), at least one"),
        ]
        for ok, key, problem in checks:
            if not ok:
                raise ConfigError(f"prepare config: {key}={getattr(self, key)!r} {problem}")
        if self.box_far is not None:
            check_box(self.box_far)

    def crop(self) -> tuple[float, list[list[float]]]:
        """The effective crop (radius_close, box_far) for this dataset."""
        r, box = CROP_DEFAULTS[self.dataset]
        return (r if self.radius_close is None else float(self.radius_close),
                box if self.box_far is None else [list(map(float, b)) for b in self.box_far])


def check_box(box_far: list[list[float]]) -> None:
    """``box_far`` must be three finite [min, max] rows with min < max (a one-row box would be broadcast)."""
    try:
        box = np.asarray(box_far, dtype=np.float64)
    except (TypeError, ValueError):
        box = np.zeros(0)
    if box.shape != (3, 2) or not np.isfinite(box).all() or not (box[:, 0] < box[:, 1]).all():
        raise ConfigError(f"prepare config: box_far={box_far!r} must be [[xmin, xmax], [ymin, ymax], [zmin, zmax]] "
                          "with finite min < max")
