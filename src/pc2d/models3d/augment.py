"""Basic 3D augmentations (paper §4.2; mmdet3d RandomFlip3D + GlobalRotScaleTrans) on (N, 3) coordinates."""

from __future__ import annotations

import numpy as np

from pc2d.models3d.config import AugmentConfig


def augment_matrix(cfg: AugmentConfig, rng: np.random.Generator) -> np.ndarray:
    """A random 4x4 transform: flips of x/y, rotation about z, isotropic scale, translation."""
    flip = np.ones(3)
    if cfg.flip:
        flip[:2] = np.where(rng.random(2) < 0.5, -1.0, 1.0)
    a = np.deg2rad(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg))
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    m = np.eye(4)
    m[:3, :3] = rng.uniform(*cfg.scale) * rot @ np.diag(flip)
    m[:3, 3] = rng.normal(0.0, cfg.translate_std, 3)
    return m


def augment(xyz: np.ndarray, cfg: AugmentConfig, rng: np.random.Generator) -> np.ndarray:
    """Apply one random transform to all points of a scan (float32 out)."""
    m = augment_matrix(cfg, rng)
    return (np.asarray(xyz, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
