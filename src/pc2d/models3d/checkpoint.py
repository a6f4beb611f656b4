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
from pc2d.models3d.minkunet import MinkUNet, build_minkunet

FORMAT = "pc2d-models3d-v1"


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` atomically (an interrupted save leaves the previous file)."""
    save_torch(path, {"format": FORMAT, **state})
    return Path(path)


REQUIRED = ("model", "config", "num_classes")


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict; a clear DataError for a missing, truncated, foreign or incomplete file."""
    state = load_torch(path, FORMAT, "3D checkpoint")
    missing = [k for k in REQUIRED if k not in state]
    if missing or not isinstance(state["config"], dict):
        raise DataError(path, f"incomplete 3D checkpoint: no {', '.join(missing) or 'config dict'} "
                              "(was it written by `pc2d train-3d`?)")
    return state


def check_resume(cfg: Train3DConfig) -> None:
    """``--resume`` continues ``last.pt`` only with the model and data it was trained with (else the weights
    would not fit, or the run would mix two trainings): name what changed."""
    from pc2d.rerun import changes

    last = Path(cfg.out) / "last.pt"
    if not last.exists():
        return
    old = checkpoint_config(read_checkpoint(last))
    diff = changes(_identity(old), _identity(cfg))
    if diff:
        raise DataError(last, f"was trained with other settings ({'; '.join(diff[:4])}); resume with those, "
                              "or choose another --out")


def _identity(cfg: Train3DConfig) -> dict[str, Any]:
    """What a resumed run must share with the checkpoint: the network and what it learns from."""
    from pc2d.config import to_dict

    d = to_dict(cfg)
    return {"model": d["model"], "init": d["init"],
            "data": {k: d["data"][k] for k in ("dataset", "root", "labels", "taxonomy", "features", "voxel_size")}}


# ``precision`` of checkpoints written before the 2D and 3D trainers shared ``amp`` (pc2d.runtime)
PRECISION_AMP = {"fp32": "none", "bf16": "bf16", "fp16": "fp16"}


def checkpoint_config(state: dict[str, Any]) -> Train3DConfig:
    """The training config stored in a checkpoint (an older ``precision`` read as the ``amp`` it means)."""
    config = dict(state["config"])
    if "precision" in config:
        config["amp"] = PRECISION_AMP[config.pop("precision")]
    return validate(load_config(Train3DConfig, [config]))


def load_minkunet(path: str | Path, device: str | torch.device = "cpu") -> tuple[MinkUNet, dict[str, Any]]:
    """(model in eval mode on ``device``, meta = the checkpoint without its tensors, plus ``cfg``)."""
    state = read_checkpoint(path)
    cfg = checkpoint_config(state)
    model = build_minkunet(cfg.model, cfg.data.features, int(state["num_classes"]))
    try:
        model.load_state_dict(state["model"])
    except RuntimeError as e:
        raise DataError(path, f"weights do not fit the stored architecture: {e}") from e
    model.bk.prepare(device)
    meta = {k: v for k, v in state.items() if k not in ("model", "optimizer", "scheduler")}
    meta["cfg"] = cfg
    return model.to(device).eval(), meta
