"""Modality images and label images from a ``Render``.

Encodings (each image is (3, H, W) float32 in [0, 1]; empty pixels are 0, black, as the authors' GL clear):

- ``intensity``: the scene's equalised intensity (already in [0, 245/255]) as grey.
- ``depth``: camera depth d as grey ``1 - min(d, depth_max) / depth_max`` (``depth_max`` = 50 m, the cap of the
  authors' depth maps): near is bright, 50 m and beyond fades to black like the background.
- ``normals``: RGB = n / 2 + 1/2, in the world (scene) frame by default, in the camera frame
  (``normals_frame="camera"``, x right, y down, z forward), or in the heading frame (``"heading"``: the world frame
  turned about its vertical axis until x is the camera's right; z stays up). A scene's world frame is its
  recording's (SemanticKITTI's first scan pose, nuScenes' map axes), so a wall's world-frame colour says which way
  its street runs in that recording; the heading frame keeps what gravity says (ground up, walls level) and drops
  that accident of the recording.
- ``rgb``: the scene's camera colours (``rgb.npy``) / 255.

Label images hold internal class ids of a target taxonomy; pixels with no point get ``empty_value``: 0
("background", the authors' choice: they train it) or ``IGNORE_LABEL`` = 255 (ignored by CrossEntropy's
``ignore_index``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from pc2d.errors import ConfigError, DataError
from pc2d.render.zbuffer import Render
from pc2d.views.camera import Camera

MODALITIES = ("intensity", "depth", "normals", "rgb")
IGNORE_LABEL = 255
DEPTH_MAX = 50.0
EMPTY_LABELS = {"background": 0, "ignore": IGNORE_LABEL}
NORMALS_FRAMES = ("world", "camera", "heading")


def point_features(scene_arrays: Any, modality: str, device: torch.device | str = "cpu") -> torch.Tensor:
    """(N, 3) float32 per-point colours of ``modality`` (intensity, normals or rgb) from a Scene or a dict.

    Depth has no per-point colour (it comes from the render) and returns an empty (0, 3) tensor.
    """
    check_modality(modality)
    if modality == "depth":
        return torch.zeros((0, 3), dtype=torch.float32, device=device)
    name = {"intensity": "intensity", "normals": "normals", "rgb": "rgb"}[modality]
    t = torch.as_tensor(np.array(_get(scene_arrays, name)), device=device)  # a copy: memory maps are read-only
    if modality == "intensity":
        return t.to(torch.float32).clamp(0.0, 1.0).unsqueeze(1).expand(-1, 3).contiguous()
    if modality == "normals":
        return t.to(torch.float32).mul(0.5).add(0.5)
    return t.to(torch.float32).div(255.0)


def modality_image(render: Render, modality: str, features: torch.Tensor | None = None,
                   camera: Camera | None = None, depth_max: float = DEPTH_MAX,
                   normals_frame: str = "world") -> torch.Tensor:
    """(3, H, W) float32 image in [0, 1] of ``modality``; ``features`` from ``point_features`` (not for depth).

    ``camera`` is needed for normals in the camera or heading frame.
    """
    check_modality(modality)
    if modality == "depth":
        grey = (1.0 - render.depth.clamp(max=depth_max) / depth_max).masked_fill(~render.mask, 0.0)
        return grey.unsqueeze(0).expand(3, -1, -1).contiguous()
    if features is None:
        raise ValueError(f"modality_image: {modality} needs the per-point features")
    img = _gather(render, features)
    if modality != "normals" or normals_frame == "world":
        return img
    if normals_frame not in NORMALS_FRAMES:
        raise ValueError(f"normals_frame must be one of {', '.join(NORMALS_FRAMES)}, got {normals_frame!r}")
    if camera is None:
        raise ValueError(f"modality_image: normals in the {normals_frame} frame need the camera")
    R = torch.as_tensor(normals_rotation(camera, normals_frame), dtype=torch.float32, device=img.device)
    n = torch.einsum("ij,jhw->ihw", R, img * 2.0 - 1.0)
    return (n * 0.5 + 0.5).clamp_(0.0, 1.0).masked_fill_(~render.mask, 0.0)


def normals_rotation(camera: Camera, frame: str) -> np.ndarray:
    """(3, 3) rotation taking world-frame normals into ``frame`` (camera or heading) for ``camera``."""
    if frame == "camera":
        return camera.world_to_cam[:3, :3]
    right = camera.cam_to_world[:3, 0]  # horizontal for a camera without roll, even looking straight down
    c, s = right[:2] / max(float(np.hypot(right[0], right[1])), 1e-12)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def label_image(render: Render, labels: torch.Tensor, empty_value: int = 0) -> torch.Tensor:
    """(H, W) int64: the class of the nearest point of every pixel, ``empty_value`` where there is none."""
    safe = render.index.clamp(min=0).reshape(-1)
    out = labels.to(torch.int64).index_select(0, safe).view(render.index.shape)
    return out.masked_fill_(~render.mask, empty_value)


def empty_label_value(name: str) -> int:
    """The label of pixels with no point: 'background' -> 0 (trained, as the authors), 'ignore' -> 255."""
    if name not in EMPTY_LABELS:
        raise ConfigError(f"empty label must be one of {sorted(EMPTY_LABELS)}, got {name!r}")
    return EMPTY_LABELS[name]


def check_modality(modality: str) -> None:
    """Raise a clear error for an unknown modality name."""
    if modality not in MODALITIES:
        raise ConfigError(f"unknown modality {modality!r}; choose one of {', '.join(MODALITIES)}")


def _gather(render: Render, features: torch.Tensor) -> torch.Tensor:
    """(3, H, W) features of each pixel's point (0 where empty): one gather of H*W rows, then a transpose."""
    H, W = render.index.shape
    safe = render.index.clamp(min=0).reshape(-1)
    img = features.index_select(0, safe).T.reshape(3, H, W).contiguous()
    return img.masked_fill_(~render.mask, 0.0)


def _get(scene_arrays: Any, name: str) -> np.ndarray:
    """An array from a Scene (attribute or ``array(name)``) or a mapping; a clear error if absent."""
    if isinstance(scene_arrays, Mapping):
        if name not in scene_arrays:
            raise DataError(None, f"the scene has no {name!r} array (needed for this modality)")
        return scene_arrays[name]
    if hasattr(scene_arrays, "has") and not scene_arrays.has(name):
        raise DataError(getattr(scene_arrays, "root", None), f"the scene has no {name}.npy (needed for this modality)")
    return scene_arrays.array(name)
