"""Camera images with 2D semantic masks as a torch Dataset: the 2D-labelled data of the rare-class experiment.

Three sources give the same items, ``{"image": (3, H, W) float32 in [0, 1], "label": (H, W) int64}`` with the
label in a target taxonomy (the same items as the PC2D datasets, so the same training code eats both):

- a SemanticKITTI- or nuScenes-format dataset with the pc2d camera masks, e.g. the synthetic world
  (``pc2d.formats``: ``NativeFormat.camera_frames``);
- Mapillary Vistas v1.2 (``pc2d.datasets.mapillary``), mapped through the authors' table
  (docs/paper-fidelity.md, "Rare classes").

Training items are resized so that the crop fits (times a random scale), randomly cropped to ``height x width``
and randomly flipped; evaluation items are resized to cover the crop and centre-cropped. The randomness of item
``i`` comes from ``(seed, i)``; a training dataset holds ``cfg.repeats`` virtual copies of every image, each with its
own augmentation, so a sampler can draw as many distinct samples as a fine-tuning run needs.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from pc2d.errors import ConfigError, DataError
from pc2d.rare.config import CameraDataConfig

MaskReader = Callable[[Path], np.ndarray]


def map_mask(raw: np.ndarray, lut: np.ndarray, path: Path | None = None) -> np.ndarray:
    """Raw ids -> target ids through ``lut`` (-1 = unknown id: an error that lists the ids and names the file)."""
    raw = np.asarray(raw, dtype=np.int64)
    inside = (raw >= 0) & (raw < len(lut))
    out = np.where(inside, lut[np.clip(raw, 0, len(lut) - 1)], -1)
    if (out < 0).any():
        raise DataError(path, f"mask has raw ids the mapping does not know: {sorted(np.unique(raw[out < 0]).tolist())}")
    return out


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image

    if not path.exists():
        raise DataError(path, "camera image not found")
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def _resize_crop(image: np.ndarray, label: np.ndarray, height: int, width: int, scale: float,
                 rng: np.random.Generator | None, focus: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Resize by ``scale`` x the factor that makes the image cover (height, width), then crop: centred without
    ``rng``, else random, or (with ``focus`` ids) around a random pixel of those classes when there is one."""
    from PIL import Image

    h, w = label.shape
    f = max(height / h, width / w) * scale
    nh, nw = max(height, round(h * f)), max(width, round(w * f))
    image = np.asarray(Image.fromarray(image).resize((nw, nh), Image.BILINEAR))
    label = np.asarray(Image.fromarray(label.astype(np.int32)).resize((nw, nh), Image.NEAREST))
    if rng is None:
        y0, x0 = (nh - height) // 2, (nw - width) // 2
    else:
        lo, hi = np.zeros(2, np.int64), np.array([nh - height, nw - width])
        hits = np.argwhere(np.isin(label, focus)) if focus is not None and len(focus) else np.empty((0, 2))
        if len(hits):  # the crop window must contain the chosen pixel
            yx = hits[rng.integers(len(hits))]
            lo, hi = np.maximum(lo, yx - (height - 1, width - 1)), np.minimum(hi, yx)
        y0, x0 = int(rng.integers(lo[0], hi[0] + 1)), int(rng.integers(lo[1], hi[1] + 1))
    return image[y0:y0 + height, x0:x0 + width], label[y0:y0 + height, x0:x0 + width]


class CameraSegDataset(Dataset):
    """Camera images + masks mapped into a target taxonomy, resized/cropped to a fixed size, flipped in training."""

    def __init__(self, samples: list[tuple[Path, Path]], read_mask: MaskReader, lut: np.ndarray,
                 cfg: CameraDataConfig, train: bool = True, seed: int = 0, focus_ids: list[int] | None = None):
        """``samples``: (image, mask) paths; ``read_mask``: path -> raw ids; ``lut``: raw id -> target id;
        ``focus_ids``: target ids that a share ``cfg.focus_prob`` of the training crops is centred on."""
        if not samples:
            raise DataError(None, "camera dataset is empty")
        self.samples = samples
        self.read_mask = read_mask
        self.lut = np.asarray(lut, dtype=np.int64)
        self.cfg = cfg
        self.train = train
        self.seed = seed
        self.repeats = max(1, cfg.repeats) if train else 1
        self.focus = np.asarray(focus_ids or [], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.samples) * self.repeats

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        image_path, mask_path = self.samples[i % len(self.samples)]
        image = _read_image(image_path)
        label = map_mask(self.read_mask(mask_path), self.lut, mask_path)
        if label.shape != image.shape[:2]:
            raise DataError(mask_path, f"mask is {label.shape}, its image {image_path.name} is {image.shape[:2]}")
        cfg = self.cfg
        rng = np.random.default_rng([self.seed, i]) if self.train else None
        scale = float(rng.uniform(cfg.scale_min, cfg.scale_max)) if rng is not None else 1.0
        focus = self.focus if rng is not None and rng.random() < cfg.focus_prob else None
        image, label = _resize_crop(image, label, cfg.height, cfg.width, scale, rng, focus)
        if rng is not None and cfg.flip and rng.random() < 0.5:
            image, label = image[:, ::-1], label[:, ::-1]
        return {
            "image": torch.from_numpy(np.ascontiguousarray(image).transpose(2, 0, 1).astype(np.float32) / 255.0),
            "label": torch.from_numpy(np.ascontiguousarray(label).astype(np.int64)),
        }


def camera_dataset(cfg: CameraDataConfig, taxonomy: str, train: bool = True, seed: int = 0) -> CameraSegDataset:
    """The camera dataset that ``cfg`` describes, with masks mapped into ``taxonomy``."""
    from pc2d.datasets.semantickitti import read_image_labels

    if cfg.format == "mapillary":
        from pc2d.datasets import mapillary

        colours = mapillary.colour_lut(mapillary.read_config(cfg.root))
        focus = _class_ids(mapillary.TARGET_CLASSES[taxonomy] if taxonomy in mapillary.TARGET_CLASSES else (),
                           cfg.focus_classes, taxonomy)
        return CameraSegDataset(mapillary.samples(cfg.root, cfg.split), lambda p: mapillary.read_label(p, colours),
                                mapillary.mapping(taxonomy), cfg, train, seed, focus)
    from pc2d.taxonomy import get_mapping, get_system

    from pc2d.formats import FORMATS

    if cfg.format not in FORMATS:
        raise DataError(None, f"unknown camera dataset format {cfg.format!r} ({', '.join(FORMATS)}, mapillary)")
    samples = FORMATS[cfg.format].camera_frames(cfg.root, cfg.version, list(cfg.sequences) or None)
    focus = _class_ids(get_system(taxonomy).classes, cfg.focus_classes, taxonomy)
    return CameraSegDataset(samples, read_image_labels, get_mapping(cfg.format, taxonomy).lut, cfg, train, seed,
                            focus)


def _class_ids(classes: tuple[str, ...] | list[str], names: list[str], taxonomy: str) -> list[int]:
    """Ids of the class ``names`` in ``classes`` (an unknown name is a config error listing the known ones)."""
    unknown = [n for n in names if n not in classes]
    if unknown:
        raise ConfigError(f"camera.focus_classes {unknown} are not classes of {taxonomy!r}: {', '.join(classes)}")
    return [list(classes).index(n) for n in names]
