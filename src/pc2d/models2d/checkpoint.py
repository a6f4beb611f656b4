"""2D checkpoints: plain dicts of tensors and primitives, so that ``torch.load(weights_only=True)`` reads them.

A checkpoint holds the transformers config as a plain dict (the model rebuilds offline, whatever ``pretrained``
was at training time), the weights, a ``meta`` dict (taxonomy, modality, model name, iteration, validation
scores) and, for runs that can resume, the training state (optimizer, scheduler, RNG).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


from pc2d.errors import DataError
from pc2d.io import load_torch, save_torch
from pc2d.models2d.zoo import Segmenter2D, network_class

FORMAT = "pc2d-model2d"
VERSION = 1


def save_checkpoint(path: str | Path, model: Segmenter2D, meta: dict[str, Any],
                    train_state: dict[str, Any] | None = None) -> None:
    """Write the model (and optionally the training state) to ``path`` atomically."""
    record = {
        "format": FORMAT,
        "version": VERSION,
        "hf_config": model.net.config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "meta": meta,
        "train_state": train_state,
    }
    save_torch(path, record)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint record; a missing, truncated or foreign file is a ``DataError`` naming it."""
    record = load_torch(path, FORMAT, "2D checkpoint")
    if record.get("version") != VERSION:
        raise DataError(path, f"2D checkpoint version {record.get('version')} is not supported (expected {VERSION})")
    return record


def model_from_record(record: dict[str, Any], path: str | Path | None = None) -> Segmenter2D:
    """Rebuild the network from the stored transformers config and load the weights (strict)."""
    hf = record["hf_config"]
    cls = network_class(hf.get("model_type", ""))
    model = Segmenter2D(cls(cls.config_class.from_dict(hf)))
    try:
        model.load_state_dict(record["state_dict"])
    except RuntimeError as e:
        raise DataError(path, f"weights do not fit the stored model config: {e}") from e
    return model


def load_segmenter(path: str | Path) -> tuple[Segmenter2D, dict[str, Any]]:
    """``(model, meta)`` from a checkpoint; the model is on the CPU in eval mode."""
    record = read_checkpoint(path)
    model = model_from_record(record, path)
    return model.eval(), dict(record["meta"])
