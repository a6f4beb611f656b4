"""Settings of a PC2D dataset: camera placement, rendering, views per split, optional voxel downsampling."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pc2d.errors import ConfigError
from pc2d.render.config import RenderConfig
from pc2d.views.placement import FAMILIES, PlacementConfig


def _val_counts() -> dict[str, int]:
    return {"car": 20, "conic": 20, "top": 5, "bottom": 5}


# the thing classes of common10, sk19 and ns16 (names compared with "-" read as "_")
THINGS = ["car", "bicycle", "motorcycle", "truck", "other_vehicle", "bus", "construction_vehicle", "trailer",
          "pedestrian", "bicyclist", "motorcyclist", "traffic_cone"]


@dataclass
class ObjectViews:
    """Beyond the paper: a share of the random training views looks at an object (``views.object_camera``).

    The anchored families show a bicycle 10 m away as a few pixels; an object view aims at a random point of
    one of ``classes`` (a class drawn uniformly among those the scene has, then one of its points), so rare
    classes are seen as often as common ones and from closer. Only random training samples (``length`` > 0)
    draw them: validation views, exports of fixed counts and the fusion's views are the anchored families.
    Off in every preset: on the CPU demo, a share of 0.25 made the members worse on held-out source views and the
    fine-tuned model worse on validation 10 on every world seed (-5.8 +- 6.0 mIoU,
    benchmarks/results/demo_settings_object_views.json).
    """

    share: float = 0.0  # probability that a random training sample is an object view (0: off, the paper)
    classes: list[str] = field(default_factory=lambda: list(THINGS))  # names of the taxonomy; others skipped


@dataclass
class PC2DConfig:
    """A PC2D dataset. ``views.counts`` are the training views per scene, ``val_counts`` the validation ones.

    ``length`` (``val_length``) = 0 enumerates exactly counts x scenes views (what ``pc2d generate`` exports);
    a positive length draws that many samples, each from a uniformly random scene, a family picked in the
    proportions of the counts and a uniformly random anchor pose (the paper's 400k on-the-fly samples).
    """

    views: PlacementConfig = field(default_factory=PlacementConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    val_counts: dict[str, int] = field(default_factory=_val_counts)
    length: int = 0
    val_length: int = 0
    voxel_size: float = 0.0  # > 0: render one point per voxel of this side (metres)
    cache_scenes: int = 4  # scenes kept in memory (as tensors) per process
    # > 0: points sorted into cells of this side (metres) once per scene, so that a view reads only the cells
    # its frustum meets (pc2d.render.cull; the same renders, several times faster on a 60-scan scene)
    cull_cell: float = 2.0
    objects: ObjectViews = field(default_factory=ObjectViews)

    def __post_init__(self) -> None:
        unknown = set(self.val_counts) - set(FAMILIES)
        if unknown:
            raise ConfigError(f"unknown camera families {sorted(unknown)} in val_counts")
        if not 0.0 <= self.objects.share <= 1.0:
            raise ConfigError(f"objects.share must be in [0, 1], got {self.objects.share}")
        if self.length < 0 or self.val_length < 0:
            raise ConfigError("length and val_length must be >= 0")

    def counts(self, split: str) -> dict[str, int]:
        """Views per scene and family of ``split`` (train or val), every family present."""
        check_split(split)
        counts = self.views.counts if split == "train" else self.val_counts
        return {f: int(counts.get(f, 0)) for f in FAMILIES}

    def split_length(self, split: str) -> int:
        """Samples of ``split`` drawn at random (0: enumerate counts x scenes instead)."""
        check_split(split)
        return self.length if split == "train" else self.val_length


# What a 2D model trained on PC2D views expects of every view it is shown: the image size and field of view,
# and how points become image pixels (not the camera poses, not the label images). 2D checkpoints record them
# (pc2d.models2d.data.trained_views) and the fusion renders its views with them.
VIEW_KEYS = {"placement": ("width", "height", "hfov_deg"),
             "render": ("image_point_size", "near", "far", "depth_max", "normals_frame")}


def view_settings(config: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The ``VIEW_KEYS`` of a PC2D config as a plain dict (``to_dict(PC2DConfig)``, or an export's info.json
    ``config``): {"placement": {...}, "render": {...}}."""
    sections = {"placement": config["views"], "render": config["render"]}
    return {section: {k: sections[section][k] for k in keys} for section, keys in VIEW_KEYS.items()}


SPLITS = ("train", "val")


def check_split(split: str) -> None:
    """Raise a clear error for an unknown split."""
    if split not in SPLITS:
        raise ConfigError(f"unknown split {split!r}; choose train or val")
