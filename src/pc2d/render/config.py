"""Renderer settings shared by PC2D generation and pseudo-labelling."""

from __future__ import annotations

from dataclasses import dataclass

from pc2d.errors import ConfigError
from pc2d.render.modalities import DEPTH_MAX, NORMALS_FRAMES


@dataclass
class RenderConfig:
    """Point sizes (pixels) for the image and the label image, the depth range and the modality encodings."""

    image_point_size: int = 2  # authors' configs: 2
    label_point_size: int = 2  # authors' configs: 2 (they also tried 6)
    near: float = 0.1  # metres; points nearer than this are not drawn
    far: float = 100.0  # metres (pyrender's default zfar)
    depth_max: float = DEPTH_MAX  # depth modality: 1 - min(d, depth_max) / depth_max
    normals_frame: str = "world"  # normals modality: world | camera | heading (pc2d.render.modalities)
    empty_label: str = "background"  # label of empty pixels: background (0, trained) | ignore (255)

    def __post_init__(self) -> None:
        if self.image_point_size < 1 or self.label_point_size < 1:
            raise ConfigError("point sizes must be >= 1")
        if not 0.0 < self.near < self.far:
            raise ConfigError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        if self.normals_frame not in NORMALS_FRAMES:
            raise ConfigError(f"normals_frame must be one of {', '.join(NORMALS_FRAMES)}, got {self.normals_frame!r}")
        if self.empty_label not in ("background", "ignore"):
            raise ConfigError(f"empty_label must be background or ignore, got {self.empty_label!r}")
