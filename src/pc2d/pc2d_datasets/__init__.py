"""PC2D datasets: rendered views of labelled scenes as 2D segmentation datasets (on the fly or exported).

``PC2DDataset`` (on the fly), ``ExportedPC2D`` (reads ``pc2d generate`` output), ``generate``, ``PC2DConfig``,
``preview_mosaic``. Loaded lazily so that ``pc2d --help`` does not import torch.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "PC2DConfig": "pc2d.pc2d_datasets.config",
    "PC2DDataset": "pc2d.pc2d_datasets.dataset",
    "ExportedPC2D": "pc2d.pc2d_datasets.export",
    "generate": "pc2d.pc2d_datasets.export",
    "preview_mosaic": "pc2d.pc2d_datasets.preview",
    "write_preview": "pc2d.pc2d_datasets.preview",
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'pc2d.pc2d_datasets' has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name]), name)


__all__ = list(_EXPORTS)
