"""Loss weights shared by the 2D and 3D trainers."""

from __future__ import annotations

import torch


def balanced_weights(labels: torch.Tensor, num_classes: int, ignore_index: int) -> torch.Tensor:
    """Per-class loss weights 1/sqrt(count) of the labels in this batch (pixels or voxels), scaled so that the
    weighted count equals the plain one: rendered views and scans are mostly road, background and vegetation,
    and a short run otherwise learns little else."""
    counts = torch.bincount(labels[labels != ignore_index].flatten(), minlength=num_classes)[:num_classes].float()
    weight = torch.where(counts > 0, counts.clamp_min(1.0).rsqrt(), torch.zeros_like(counts))
    return weight * counts.sum() / (weight * counts).sum().clamp_min(1e-12)
