"""Mixed precision of the 2D models, shared by training (``amp`` of Train2DConfig) and pseudo-labelling
(``amp`` of FusionConfig): which autocast dtype a setting means on a device, and the autocast context."""

from __future__ import annotations

import contextlib

import torch

from pc2d.errors import ConfigError
from pc2d.models2d.config import AMP


def autocast_dtype(amp: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype of a run; None means fp32.

    CUDA: bf16 where supported (auto), else fp16. CPU: bf16 only when asked for (``amp=bf16``: 1.4x faster
    SegFormer-b0 training steps on CPUs with AVX512-BF16), else fp32, so that CPU runs stay reproducible.
    """
    if amp not in AMP:
        raise ConfigError(f"amp must be one of {', '.join(AMP)}, got {amp!r}")
    if device.type != "cuda":
        return torch.bfloat16 if amp == "bf16" else None
    if amp == "none":
        return None
    if amp == "auto":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    return {"bf16": torch.bfloat16, "fp16": torch.float16}[amp]


def autocast(dtype: torch.dtype | None, device: torch.device) -> contextlib.AbstractContextManager:
    """Autocast to ``dtype`` on ``device`` (from ``autocast_dtype``); no autocast for None (fp32)."""
    return torch.autocast(device.type, dtype=dtype) if dtype is not None else contextlib.nullcontext()
