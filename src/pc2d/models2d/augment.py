"""Training augmentations on batches of tensors: random resize, crop (or pad), horizontal flip, photometric jitter.

They run on the training device after collation, drawing from an explicit ``torch.Generator`` seeded by
(seed, rank, iteration), so that a resumed run sees the same augmentations as an uninterrupted one.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from pc2d.models2d.config import AugmentConfig


def augment_batch(images: torch.Tensor, labels: torch.Tensor, modality: str, cfg: AugmentConfig,
                  ignore_index: int, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Augment (B,3,H,W) images in [0,1] and (B,H,W) labels into (B,3,crop_h,crop_w) / (B,crop_h,crop_w)."""
    jitter = modality in cfg.photometric_modalities
    out = [_augment_one(img, lab, cfg, ignore_index, jitter, gen) for img, lab in zip(images, labels)]
    return torch.stack([o[0] for o in out]), torch.stack([o[1] for o in out])


def _uniform(gen: torch.Generator, low: float, high: float) -> float:
    return low + (high - low) * torch.rand((), generator=gen).item()


def _augment_one(img: torch.Tensor, lab: torch.Tensor, cfg: AugmentConfig, ignore_index: int, jitter: bool,
                 gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    scale = _uniform(gen, cfg.scale_min, cfg.scale_max) * _base_factor(img.shape[1], img.shape[2], cfg.resize_scale)
    size = (max(1, round(img.shape[1] * scale)), max(1, round(img.shape[2] * scale)))
    img = F.interpolate(img[None], size=size, mode="bilinear", align_corners=False)[0]
    lab = F.interpolate(lab[None, None].float(), size=size, mode="nearest")[0, 0].long()
    img, lab = _random_crop(img, lab, cfg.crop_height, cfg.crop_width, ignore_index, gen, cfg.cat_max_ratio)
    if _uniform(gen, 0.0, 1.0) < cfg.flip:
        img, lab = img.flip(-1), lab.flip(-1)
    if jitter:
        img = photometric(img, cfg, gen)
    return img, lab


def _base_factor(height: int, width: int, scale: list[int]) -> float:
    """mmseg's keep-ratio rescale factor of an image to ``scale`` (W, H): the larger edge to the larger side,
    the smaller edge to the smaller side, whichever is tighter; 1.0 without a scale."""
    if not scale:
        return 1.0
    return min(max(scale) / max(height, width), min(scale) / min(height, width))


def _random_crop(img: torch.Tensor, lab: torch.Tensor, h: int, w: int, ignore_index: int,
                 gen: torch.Generator, cat_max_ratio: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """A random h x w window; smaller images are padded (image 0, label ``ignore_index``) at the bottom right.
    With ``cat_max_ratio`` < 1, windows are redrawn (10 times at most, as mmseg) until no class covers that
    share of the labelled pixels and at least two classes are there."""
    pad_h, pad_w = max(0, h - img.shape[1]), max(0, w - img.shape[2])
    if pad_h or pad_w:
        img = F.pad(img, (0, pad_w, 0, pad_h), value=0.0)
        lab = F.pad(lab, (0, pad_w, 0, pad_h), value=ignore_index)
    top, left = _window(img.shape[1] - h, img.shape[2] - w, gen)
    for _ in range(10 if cat_max_ratio < 1.0 else 0):
        if _mixed(lab[top:top + h, left:left + w], ignore_index, cat_max_ratio):
            break
        top, left = _window(img.shape[1] - h, img.shape[2] - w, gen)
    return img[:, top:top + h, left:left + w], lab[top:top + h, left:left + w]


def _window(max_top: int, max_left: int, gen: torch.Generator) -> tuple[int, int]:
    top = int(torch.randint(max_top + 1, (), generator=gen))
    return top, int(torch.randint(max_left + 1, (), generator=gen))


def _mixed(lab: torch.Tensor, ignore_index: int, cat_max_ratio: float) -> bool:
    """Whether a label window has two classes or more and none covering ``cat_max_ratio`` of it."""
    counts = torch.unique(lab[lab != ignore_index], return_counts=True)[1]
    return len(counts) > 1 and float(counts.max()) / float(counts.sum()) < cat_max_ratio


def photometric(img: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    """Photometric jitter of ``cfg.photometric``: ``basic`` = brightness, contrast, saturation (a mix with the
    grey image), each with p=0.5, in this order; ``mmseg`` = mmseg's PhotoMetricDistortion (``mmseg_photometric``)."""
    if cfg.photometric == "mmseg":
        return mmseg_photometric(img, cfg, gen)
    if _uniform(gen, 0.0, 1.0) < 0.5:
        img = img + _uniform(gen, -cfg.brightness, cfg.brightness)
    if _uniform(gen, 0.0, 1.0) < 0.5:
        img = img * _uniform(gen, 1.0 - cfg.contrast, 1.0 + cfg.contrast)
    if _uniform(gen, 0.0, 1.0) < 0.5:
        grey = img.mean(dim=0, keepdim=True)
        img = grey + (img - grey) * _uniform(gen, 1.0 - cfg.saturation, 1.0 + cfg.saturation)
    return img.clamp(0.0, 1.0)


def mmseg_photometric(img: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator) -> torch.Tensor:
    """mmseg's PhotoMetricDistortion on an image in [0, 1]: brightness; contrast first or last (a coin); then in
    HSV, saturation scaled and hue shifted by up to ``cfg.hue`` (a fraction of the colour circle); each step
    with p=0.5, the image clipped after each."""
    if _uniform(gen, 0.0, 1.0) < 0.5:
        img = (img + _uniform(gen, -cfg.brightness, cfg.brightness)).clamp(0.0, 1.0)
    contrast_first = _uniform(gen, 0.0, 1.0) < 0.5

    def contrast(x: torch.Tensor) -> torch.Tensor:
        if _uniform(gen, 0.0, 1.0) < 0.5:
            x = (x * _uniform(gen, 1.0 - cfg.contrast, 1.0 + cfg.contrast)).clamp(0.0, 1.0)
        return x

    if contrast_first:
        img = contrast(img)
    h, sat, v = rgb_to_hsv(img)
    if _uniform(gen, 0.0, 1.0) < 0.5:
        sat = (sat * _uniform(gen, 1.0 - cfg.saturation, 1.0 + cfg.saturation)).clamp(0.0, 1.0)
    if _uniform(gen, 0.0, 1.0) < 0.5:
        h = (h + _uniform(gen, -cfg.hue, cfg.hue)) % 1.0
    img = hsv_to_rgb(h, sat, v)
    return img if contrast_first else contrast(img)


def rgb_to_hsv(img: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(3, H, W) RGB in [0, 1] -> hue (a fraction of the circle), saturation, value, each (H, W)."""
    r, g, b = img
    v, _ = img.max(dim=0)
    c = v - img.min(dim=0).values
    safe = c.clamp_min(1e-12)
    h = torch.where(v == r, ((g - b) / safe) % 6, torch.where(v == g, (b - r) / safe + 2, (r - g) / safe + 4))
    h = torch.where(c > 0, h / 6, torch.zeros_like(h))
    return h, torch.where(v > 0, c / v.clamp_min(1e-12), torch.zeros_like(v)), v


def hsv_to_rgb(h: torch.Tensor, s: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """The inverse of ``rgb_to_hsv``: (3, H, W) RGB."""
    k = (torch.tensor([5.0, 3.0, 1.0], device=h.device).view(3, 1, 1) + h * 6) % 6
    return v - v * s * (torch.minimum(k, 4 - k).clamp(0.0, 1.0))
