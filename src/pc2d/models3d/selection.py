"""Which pseudo-labels a fine-tuning trusts: per-class confidence thresholds (CBST-style) and their application.

Shared by the self-training baseline (the source model's own predictions) and the method's fine-tuning on
``pc2d pseudo-label`` trees, so that both select their pseudo-labels by the same rule.
"""

from __future__ import annotations

import numpy as np

from pc2d.models3d.config import SelfTrainConfig


def class_thresholds(conf: np.ndarray, ids: np.ndarray, num_classes: int, cfg: SelfTrainConfig) -> np.ndarray:
    """(K,) confidence needed per predicted class (class 0 never kept)."""
    thr = np.full(num_classes, np.inf)
    if cfg.mode == "threshold":
        thr[1:] = cfg.threshold
        return thr
    for c in range(1, num_classes):
        sel = conf[ids == c]
        if sel.size:
            thr[c] = np.quantile(sel, 1.0 - cfg.top_p)
    return thr


def select(conf: np.ndarray, ids: np.ndarray, thr: np.ndarray) -> np.ndarray:
    """Pseudo-labels: the predicted class where confident enough, else 0 (ignored)."""
    return np.where(conf >= thr[ids], ids, 0)
