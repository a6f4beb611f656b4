"""Evaluation of native predictions against native ground truth: one confusion matrix per split.

Ground truth and predictions are both raw dataset ids (SemanticKITTI/SynLiDAR ``.label`` uint32 low 16 bits,
nuScenes lidarseg uint8); both go through the same taxonomy mapping. Every labelled scan of the chosen sequences
or scenes must have a prediction with exactly its number of points (never silently truncated).
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pc2d.errors import DataError
from pc2d.formats import FORMATS, Native, NativeFormat, get_format
from pc2d.metrics import ConfusionMatrix
from pc2d.taxonomy import LabelMap, get_mapping, get_system

Pair = tuple[np.ndarray, Path, np.ndarray, Path]  # ground truth raw ids and file, prediction raw ids and file


@dataclass
class Evaluation:
    """The result of one evaluation: the matrix, the class names and what was evaluated."""

    dataset: str
    taxonomy: str
    confusion: ConfusionMatrix
    class_names: list[str]
    units: list[str]  # sequences or scenes
    num_scans: int

    def report(self, rule: str = "semantickitti") -> dict:
        """The JSON record: ``classes``, ``iou`` (name -> %), ``miou``, ``acc`` (%), ``confusion`` and context."""
        s = self.confusion.scores(rule, self.class_names)
        return {
            "dataset": self.dataset,
            "taxonomy": self.taxonomy,
            "rule": rule,
            "units": self.units,
            "num_scans": self.num_scans,
            "num_points": s["num_points"],
            "classes": self.class_names[1:],
            "iou": {n: _pct(v) for n, v in s["per_class"].items()},
            "miou": _pct(s["miou"]),
            "acc": _pct(s["acc"]),
            "confusion": self.confusion.matrix.tolist(),
        }


def _pct(v: float) -> float | None:
    return None if np.isnan(v) else round(100.0 * float(v), 4)


def _pairs(fmt: NativeFormat, native: Native, pred: Path, groups: list[str],
           only: Collection[tuple[str, str]] | None = None) -> Iterator[Pair]:
    """Ground truth and prediction of every labelled scan of ``groups`` (nuScenes: the key frames), or of the
    (group, frame) scans of ``only`` among them."""
    find = fmt.find_prediction(pred)
    for group in groups:
        for scan in native.scans(group):
            if only is not None and (scan.group, scan.frame) not in only:
                continue
            gt = native.labels(scan)
            if gt is None:
                continue
            path = find(scan)
            if path is None or not path.exists():
                raise DataError(path or pred, f"prediction missing for a labelled scan ({group}/{scan.frame})")
            yield gt, native.label_path(scan), fmt.read_label_file(path, len(gt), "predictions"), path


def evaluate(dataset: str, root: str | Path, pred: str | Path, taxonomy: str = "common10",
             units: list[str] | None = None, version: str | None = None, unknown: str = "error",
             progress: bool = True, only: Collection[tuple[str, str]] | None = None) -> Evaluation:
    """Accumulate one confusion matrix over ``units`` (sequences or scenes; default: those predicted), or over
    the (group, frame) scans of ``only`` among them (e.g. the scans of a subset of prepared scenes).

    ``unknown="ignore"`` maps raw ids that the dataset's table does not know to class 0 instead of failing.
    """
    root, pred = Path(root), Path(pred)
    labelled = [name for name, f in FORMATS.items() if f.labelled]
    if dataset not in labelled:
        raise DataError(None, f"unknown dataset {dataset!r}; known: {', '.join(labelled)}")
    if not pred.is_dir():
        raise DataError(pred, "prediction folder not found")
    mapping: LabelMap = get_mapping(dataset, taxonomy)
    system = get_system(taxonomy)
    fmt = get_format(dataset)
    native = fmt.open(root, version)
    units = fmt.tree_groups(native, pred, units)
    pairs = _pairs(fmt, native, pred, units, set(only) if only is not None else None)
    cm = ConfusionMatrix(system.num_classes)
    from tqdm import tqdm

    n = 0
    for gt, gt_path, pr, pr_path in tqdm(pairs, desc=f"evaluate {dataset}", unit="scan", disable=not progress):
        cm.update(mapping(gt, unknown, gt_path), mapping(pr, unknown, pr_path))
        n += 1
    if n == 0:
        raise DataError(root, f"no labelled scans in {', '.join(units)}")
    return Evaluation(dataset, system.name, cm, system.classes, list(units), n)
