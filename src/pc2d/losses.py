"""Loss weights shared by the 2D and 3D trainers."""

from __future__ import annotations

import torch


def balanced_weights(labels: torch.Tensor, num_classes: int, ignore_index: int) -> torch.Tensor:
    """Per-class loss weights 1/sqrt(count) of the labels in this batch (pixels or voxels), scaled so that the
    weighted count equals the plain one: rendered views and scans are mostly road, background and vegetation,
    and a short run otherwise learns little else."""
    counts = torch.bincount(labels[labels != ignore_index].flatten(), minlength=num_classes)[:num_classes].float()
    return count_weights(counts)


def count_weights(counts: torch.Tensor) -> torch.Tensor:
    """``balanced_weights`` of per-class ``counts`` (C,), which may be soft targets' class mass: counting their
    hard labels instead would give a class whose mass they spread over many points the large weight of its few
    labels, and with it most of the loss."""
    weight = torch.where(counts > 0, counts.clamp_min(1.0).rsqrt(), torch.zeros_like(counts))
    return weight * counts.sum() / (weight * counts).sum().clamp_min(1e-12)
