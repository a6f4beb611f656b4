"""Evaluation of native predictions against native ground truth: one confusion matrix per split.

Ground truth and predictions are both raw dataset ids (SemanticKITTI/SynLiDAR ``.label`` uint32 low 16 bits,
nuScenes lidarseg uint8); both go through the same taxonomy mapping. Every labelled scan of the chosen sequences
or scenes must have a prediction with exactly its number of points (never silently truncated).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pc2d.datasets import nuscenes, semantickitti
from pc2d.errors import DataError
from pc2d.metrics import ConfusionMatrix
from pc2d.taxonomy import LabelMap, get_mapping, get_system

DATASETS = ("semantickitti", "nuscenes", "synlidar")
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


def _kitti_pairs(root: Path, pred: Path, sequences: list[str] | None,
                 lidar_frame_poses: bool) -> tuple[list[str], Iterator[Pair]]:
    """(sequences, iterator of pairs) for a SemanticKITTI-format dataset."""
    if sequences is None:
        sequences = semantickitti.sequence_names(pred)
        if not sequences:
            raise DataError(pred / "sequences", "no prediction sequences")
    seqs = [semantickitti.Sequence(root, s, lidar_frame_poses=lidar_frame_poses) for s in sequences]
    for seq in seqs:
        check_no_stray_predictions(seq, pred)

    def pairs() -> Iterator[Pair]:
        for seq in seqs:
            for i in range(seq.num_scans):
                num_points = seq.num_points(i)
                gt = seq.labels(i, num_points)
                if gt is None:
                    continue
                path = seq.prediction_path(i, pred)
                if not path.exists():
                    raise DataError(path, "prediction missing for a labelled scan")
                predicted = semantickitti.read_labels(path, num_points) & np.uint32(0xFFFF)
                yield gt, seq.label_path(i), predicted, path

    return sequences, pairs()


def check_no_stray_predictions(seq: semantickitti.Sequence, pred: Path) -> None:
    """A prediction file of a scan the sequence does not have means the trees do not match: say so."""
    folder = semantickitti.prediction_path(pred, seq.seq, "x").parent
    frames = set(seq.frames)
    stray = sorted(p for p in folder.glob("*.label") if p.stem not in frames) if folder.is_dir() else []
    if stray:
        raise DataError(stray[0], f"a prediction for a scan that {seq.dir} does not have "
                                  f"({len(stray)} such file(s)); is --root the dataset these predictions are of?")


def _nuscenes_pairs(root: Path, pred: Path, scenes: list[str] | None,
                    version: str | None) -> tuple[list[str], Iterator[Pair]]:
    """(scenes, iterator of pairs) over the labelled key frames."""
    reader = nuscenes.NuScenesReader(root, version)
    found: dict[str, Path] = {}
    for p in sorted((pred / "lidarseg").glob("*/*_lidarseg.bin")):
        tok = p.name[: -len("_lidarseg.bin")]
        if tok in found:
            raise DataError(p, f"a second prediction for {tok} (also in {found[tok].parent.name}/)")
        found[tok] = p
    known = {sd["token"] for sd in reader.nusc.sample_data}
    stray = sorted(p for tok, p in found.items() if tok not in known)
    if stray:
        raise DataError(stray[0], f"a prediction for a sample_data token that {root} does not have "
                                  f"({len(stray)} such file(s)); is --root the dataset these predictions are of?")
    if scenes is None:
        scenes = [s for s in reader.scene_names() if any(w.token in found for w in reader.key_frames(s))]
        if not scenes:
            raise DataError(pred / "lidarseg", "no prediction matches a sample_data token of the dataset")

    def pairs() -> Iterator[Pair]:
        for scene in scenes:
            for sweep in reader.key_frames(scene):
                gt = reader.labels(sweep)
                if gt is None:
                    continue
                path = found.get(sweep.token)
                if path is None:
                    raise DataError(pred / "lidarseg", f"no prediction for key frame {sweep.token} of {scene}")
                labels = np.fromfile(path, dtype=np.uint8)
                if labels.size != gt.size:
                    raise DataError(path, f"has {labels.size} predictions but the sweep has {gt.size} points")
                yield gt, reader.label_path(sweep), labels, path

    return scenes, pairs()


def evaluate(dataset: str, root: str | Path, pred: str | Path, taxonomy: str = "common10",
             units: list[str] | None = None, version: str | None = None, unknown: str = "error",
             progress: bool = True) -> Evaluation:
    """Accumulate one confusion matrix over ``units`` (sequences or scenes; default: those predicted).

    ``unknown="ignore"`` maps raw ids that the dataset's table does not know to class 0 instead of failing.
    """
    root, pred = Path(root), Path(pred)
    if dataset not in DATASETS:
        raise DataError(None, f"unknown dataset {dataset!r}; known: {', '.join(DATASETS)}")
    if not pred.is_dir():
        raise DataError(pred, "prediction folder not found")
    mapping: LabelMap = get_mapping(dataset, taxonomy)
    system = get_system(taxonomy)
    if dataset == "nuscenes":
        units, pairs = _nuscenes_pairs(root, pred, units, version)
    else:
        units, pairs = _kitti_pairs(root, pred, units, lidar_frame_poses=dataset == "synlidar")
    cm = ConfusionMatrix(system.num_classes)
    from tqdm import tqdm

    n = 0
    for gt, gt_path, pr, pr_path in tqdm(pairs, desc=f"evaluate {dataset}", unit="scan", disable=not progress):
        cm.update(mapping(gt, unknown, gt_path), mapping(pr, unknown, pr_path))
        n += 1
    if n == 0:
        raise DataError(root, f"no labelled scans in {', '.join(units)}")
    return Evaluation(dataset, system.name, cm, system.classes, list(units), n)
