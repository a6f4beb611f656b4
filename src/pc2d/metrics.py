"""Semantic segmentation metrics: one confusion matrix accumulated over a whole split, IoU, mIoU, accuracy.

Class 0 is ignore/background: points whose ground truth is 0 are never counted and class 0 is never reported.
The two conventions differ only for a *prediction* of 0 on a labelled point:

- ``semantickitti`` (semantic-kitti-api and mmdet3d ``seg_eval``, the paper's numbers): it is a miss, a false
  negative of the true class;
- ``nuscenes`` (the nuScenes lidarseg devkit): it is not counted, as the devkit zeroes the ignore column.

mIoU is the nan-mean over classes 1..K-1, so classes absent from both ground truth and predictions (IoU NaN) do
not count. Scores are always computed from the global matrix, never as a mean of per-scene scores.
"""

from __future__ import annotations

import numpy as np

RULES = ("semantickitti", "nuscenes")


class ConfusionMatrix:
    """A (K, K) int64 confusion matrix, rows = ground truth, columns = prediction (internal ids 0..K-1)."""

    def __init__(self, num_classes: int):
        self.num_classes = num_classes
        self.matrix = np.zeros((num_classes, num_classes), dtype=np.int64)

    def update(self, gt: np.ndarray, pred: np.ndarray) -> None:
        """Add one batch of points; points with ground truth 0 are dropped."""
        gt = np.asarray(gt).astype(np.int64, copy=False).ravel()
        pred = np.asarray(pred).astype(np.int64, copy=False).ravel()
        if gt.shape != pred.shape:
            raise ValueError(f"{gt.size} ground-truth labels but {pred.size} predictions")
        k = self.num_classes
        for name, a in (("ground truth", gt), ("prediction", pred)):
            if a.size and (a.min() < 0 or a.max() >= k):
                raise ValueError(f"{name} ids must lie in 0..{k - 1}, got {a.min()}..{a.max()}")
        keep = gt != 0
        self.matrix += np.bincount(gt[keep] * k + pred[keep], minlength=k * k).reshape(k, k)

    def merge(self, other: "ConfusionMatrix") -> "ConfusionMatrix":
        """Add another matrix of the same size (e.g. from another worker); returns self."""
        if other.num_classes != self.num_classes:
            raise ValueError(f"cannot merge {other.num_classes} classes into {self.num_classes}")
        self.matrix += other.matrix
        return self

    def counted(self, rule: str = "semantickitti") -> np.ndarray:
        """The matrix the rule scores: ``nuscenes`` zeroes the ignore column (and row)."""
        if rule not in RULES:
            raise ValueError(f"unknown rule {rule!r}; known: {', '.join(RULES)}")
        m = self.matrix.copy()
        m[0, :] = 0
        if rule == "nuscenes":
            m[:, 0] = 0
        return m

    def scores(self, rule: str = "semantickitti", class_names: list[str] | None = None) -> dict:
        """``iou`` (K,) with NaN for class 0 and absent classes, ``miou``, ``acc``; with names, ``per_class``."""
        m = self.counted(rule)
        tp = np.diag(m).astype(np.float64)
        union = m.sum(axis=0) + m.sum(axis=1) - tp
        with np.errstate(divide="ignore", invalid="ignore"):
            iou = np.where(union > 0, tp / union, np.nan)
        iou[0] = np.nan
        total = m.sum()
        valid = iou[1:][~np.isnan(iou[1:])]
        out = {
            "iou": iou,
            "miou": float(valid.mean()) if valid.size else float("nan"),
            "acc": float(tp.sum() / total) if total else float("nan"),
            "num_points": int(total),
            "rule": rule,
        }
        if class_names is not None:
            if len(class_names) != self.num_classes:
                raise ValueError(f"{len(class_names)} class names for {self.num_classes} classes")
            out["per_class"] = {n: float(v) for n, v in zip(class_names[1:], iou[1:])}
        return out


def format_table(scores: dict, class_names: list[str]) -> str:
    """A per-class IoU table in percent (class 0 left out), then mIoU and accuracy."""
    width = max(len(n) for n in [*class_names[1:], "mIoU", "accuracy"])
    lines = [f"{'class':<{width}}  IoU (%)", "-" * (width + 9)]
    lines += [f"{n:<{width}}  {_pct(v):>7}" for n, v in zip(class_names[1:], scores["iou"][1:])]
    lines += ["-" * (width + 9), f"{'mIoU':<{width}}  {_pct(scores['miou']):>7}",
              f"{'accuracy':<{width}}  {_pct(scores['acc']):>7}"]
    if "rule" in scores:
        lines.append(f"(ignore rule: {scores['rule']}, {scores.get('num_points', 0)} points)")
    return "\n".join(lines)


def _pct(v: float) -> str:
    return "n/a" if np.isnan(v) else f"{100 * v:.1f}"
