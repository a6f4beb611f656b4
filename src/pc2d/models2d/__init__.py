"""2D segmentation models (transformers SegFormer / Mask2Former), training, inference, ensembles.

Public API (imported lazily, so that ``pc2d --help`` does not import torch):

- ``build_segmenter(cfg: Model2DConfig, num_classes) -> Segmenter2D`` and the zoo names in ``ZOO``;
- ``predict_probs(model, images (B,3,H,W) in [0,1]) -> (B,C,H,W)`` class probabilities at input resolution;
- ``save_checkpoint`` / ``load_segmenter(path) -> (model, meta)`` (``torch.load(weights_only=True)``);
- ``load_ensemble(path, device) -> Ensemble`` with ``.taxonomy`` and ``.members`` (``Member(modality, model, weight)``);
- ``train_model`` (one modality, datasets given) and ``train_ensemble`` (what ``pc2d train-2d`` runs).
"""

from __future__ import annotations

from pc2d.lazy import lazy_exports

_EXPORTS = {
    "Model2DConfig": "config", "Train2DConfig": "config",
    "ZOO": "zoo", "Segmenter2D": "zoo", "build_segmenter": "zoo", "predict_probs": "zoo",
    "save_checkpoint": "checkpoint", "load_segmenter": "checkpoint",
    "Ensemble": "ensemble", "Member": "ensemble", "MemberSpec": "ensemble", "load_ensemble": "ensemble",
    "read_ensemble_file": "ensemble", "write_ensemble_file": "ensemble",
    "train_model": "train", "train_ensemble": "train", "TrainResult": "train",
}

__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
