"""PC2D datasets: rendered views of labelled scenes as 2D segmentation datasets (on the fly or exported).

``PC2DDataset`` (on the fly), ``ExportedPC2D`` (reads ``pc2d generate`` output), ``generate``, ``PC2DConfig``,
``preview_mosaic``. Loaded lazily so that ``pc2d --help`` does not import torch.
"""

from __future__ import annotations

from pc2d.lazy import lazy_exports

_EXPORTS = {
    "PC2DConfig": "config",
    "PC2DDataset": "dataset",
    "ExportedPC2D": "export",
    "generate": "export",
    "preview_mosaic": "preview",
    "write_preview": "preview",
}


__getattr__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
