"""3D checkpoints: one ``torch.save`` dict of tensors and plain values, written atomically, read with
``torch.load(weights_only=True)`` (no pickled code runs on load).

Keys: ``format``, ``model`` (state dict), ``config`` (the ``Train3DConfig`` as a dict), ``num_classes``,
``taxonomy``, ``iteration`` (iterations done), ``total_iterations``; ``last.pt`` adds ``optimizer`` and
``scheduler`` so ``--resume`` continues exactly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from pc2d.config import load_config
from pc2d.errors import DataError
from pc2d.io import load_torch, save_torch
from pc2d.models3d.config import Train3DConfig, validate
from pc2d.models3d.minkunet import MinkUNet, build_model

FORMAT = "pc2d-models3d-v1"


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` atomically (an interrupted save leaves the previous file)."""
    save_torch(path, {"format": FORMAT, **state})
    return Path(path)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict; a clear DataError for a missing, truncated or foreign file."""
    return load_torch(path, FORMAT, "3D checkpoint")


def checkpoint_config(state: dict[str, Any]) -> Train3DConfig:
    """The training config stored in a checkpoint."""
    return validate(load_config(Train3DConfig, [state["config"]]))


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> tuple[MinkUNet, dict[str, Any]]:
    """(model in eval mode on ``device``, meta = the checkpoint without its tensors, plus ``cfg``)."""
    state = read_checkpoint(path)
    cfg = checkpoint_config(state)
    model = build_model(cfg.model, cfg.data.features, int(state["num_classes"]))
    try:
        model.load_state_dict(state["model"])
    except RuntimeError as e:
        raise DataError(path, f"weights do not fit the stored architecture: {e}") from e
    model.bk.prepare(device)
    meta = {k: v for k, v in state.items() if k not in ("model", "optimizer", "scheduler")}
    meta["cfg"] = cfg
    return model.to(device).eval(), meta
