"""Beyond the paper: a 3D model's class distribution as a prior in each scene point's fused pseudo-label.

The 2D vote and a 3D model trained on the source err in different places (on the demo's target the vote misses
the two-wheelers and other vehicles that the source-only MinkUNet partly finds); xMUDA labels its target by
averaging its 2D and 3D softmax for that reason. With ``fusion.prior_weight = w > 0`` every seen point's fused
distribution becomes ``vote[0]`` for class 0 and ``(1 - w) * vote[c] + w * (1 - vote[0]) * prior[c]`` for the
others: the 3D model never learns class 0 (the 2D models' unmapped classes: buildings, poles), so it shares only
the mass that the vote gives the other classes and re-ranks them. The prior is the model's softmax over the
original points of each of the scene's scans (read from the dataset the scene was prepared from, as the
self-training baseline reads them), taken at the scene's points.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from pc2d.errors import ConfigError


def load_prior_model(checkpoint: str | Path, taxonomy: str, device: torch.device) -> tuple[Any, Any]:
    """(MinkUNet in eval mode, its training config) of ``checkpoint``; a model of another taxonomy is refused."""
    from pc2d.models3d.checkpoint import load_minkunet

    model, meta = load_minkunet(checkpoint, device)
    trained = meta["cfg"].data.taxonomy
    if trained != taxonomy:
        raise ConfigError(f"fusion.prior_checkpoint {str(checkpoint)!r} predicts the {trained} classes, the 2D "
                          f"ensemble the {taxonomy} classes: give a 3D model of {taxonomy}")
    return model, meta["cfg"]


def scene_prior(scene: Any, model: Any, train_cfg: Any) -> Tensor:
    """(N, C) class distribution of every scene point from ``model`` (column 0 all zero), in scene order."""
    from pc2d.formats import get_format
    from pc2d.models3d.predict import predict_scans
    from pc2d.runtime import torch_threads

    version = (scene.meta.get("config") or {}).get("nuscenes_version")
    native = get_format(scene.dataset).open(scene.meta["source_root"], version)
    group = str(scene.meta["sequence"])
    scan_index = torch.from_numpy(np.asarray(scene.scan_index, dtype=np.int64))
    point_index = torch.from_numpy(np.asarray(scene.point_index, dtype=np.int64))
    device = next(model.parameters()).device
    prior = torch.zeros(scene.num_points, int(model.num_classes), device=device)
    by_frame = {scan.frame: scan for scan in native.scans(group, all_sweeps=True)}
    scans = ((i, native.points(by_frame[str(frame)])) for i, frame in enumerate(scene.scans))
    with torch_threads(train_cfg.threads):
        for i, probs in predict_scans(model, scans, train_cfg.data):
            rows = torch.nonzero(scan_index == i).squeeze(1)
            prior[rows.to(device), 1:] = probs[point_index[rows].to(device)]
    return prior


def mix_prior(probs: Tensor, prior: Tensor, weight: float) -> Tensor:
    """The vote's distributions ``probs`` (N, C) with the 3D ``prior`` mixed in (module docstring); rows the
    vote never saw (all zero) stay all zero."""
    foreground = probs[:, 1:].sum(1, keepdim=True)
    out = probs.clone()
    out[:, 1:] = (1 - weight) * probs[:, 1:] + weight * foreground * prior[:, 1:]
    return out
