"""Class histograms of a simulated dataset: labelled points and instances per class, per sequence and per split.

``pc2d simulate`` writes ``pc2d_class_histogram.json`` beside the data, so that a user sees which classes a
split can teach or score before training anything. A thing instance counts once it has ``MIN_INSTANCE_POINTS``
labelled points in the sequence (a car seen by three beams is not an example of a car).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.io import write_json
from pc2d.taxonomy import THING_CLASSES

MIN_INSTANCE_POINTS = 20
SYSTEMS = ("common10", "sk19", "ns16")  # the target systems whose histograms are written, where the format maps
FILE = "pc2d_class_histogram.json"
PAPER_SPLITS = ("train", "val", "test")  # the splits of pc2d.datasets.splits the histogram aggregates


@dataclass
class SequenceCounts:
    """Raw-id point counts and per-instance point counts of one sequence's labelled scans."""

    points: Counter = field(default_factory=Counter)
    instances: Counter = field(default_factory=Counter)  # (raw id, instance id) -> points

    def add(self, raw: np.ndarray, instance: np.ndarray) -> None:
        ids, n = np.unique(raw, return_counts=True)
        self.points.update(dict(zip(ids.tolist(), n.tolist())))
        thing = instance > 0
        if thing.any():
            pairs, n = np.unique(np.stack([raw[thing], instance[thing]], 1), axis=0, return_counts=True)
            self.instances.update({(int(a), int(b)): int(c) for (a, b), c in zip(pairs, n)})

    def to_json(self) -> dict[str, Any]:
        return {"points": {str(k): v for k, v in sorted(self.points.items())},
                "instances": [[a, b, n] for (a, b), n in sorted(self.instances.items())]}

    @staticmethod
    def from_json(d: dict[str, Any]) -> "SequenceCounts":
        return SequenceCounts(Counter({int(k): v for k, v in d["points"].items()}),
                              Counter({(a, b): n for a, b, n in d["instances"]}))


def per_class(counts: SequenceCounts, fmt: str, system: str) -> dict[str, dict[str, float]]:
    """points, share of the labelled (class > 0) points, instance count, and the share of the class's points
    that moving objects left (raw classes named ``moving-*``: in a registered scene, their trails) of every
    class of ``system``."""
    from pc2d.taxonomy import get_mapping, get_raw_system, get_system

    mapping, classes = get_mapping(fmt, system), get_system(system).classes
    names = get_raw_system(fmt).names
    points = np.zeros(len(classes), dtype=np.int64)
    moving = np.zeros(len(classes), dtype=np.int64)
    raws = np.array(list(counts.points), dtype=np.int64)
    n_raw = np.array(list(counts.points.values()), dtype=np.int64)
    cls = mapping(raws, unknown="ignore")
    np.add.at(points, cls, n_raw)
    np.add.at(moving, cls, n_raw * np.array([names.get(int(r), "").startswith("moving-") for r in raws]))
    pairs = list(counts.instances.items())
    cls_of = mapping(np.array([raw for (raw, _), _ in pairs], dtype=np.int64), unknown="ignore")
    instances: dict[int, set[int]] = {}
    for ((_, inst), n), cls in zip(pairs, cls_of.tolist()):
        if cls > 0 and n >= MIN_INSTANCE_POINTS:
            instances.setdefault(cls, set()).add(inst)
    labelled = max(int(points[1:].sum()), 1)
    return {name: {"points": int(points[c]), "share": float(points[c] / labelled),
                   "instances": len(instances.get(c, ())), "moving_share": float(moving[c] / max(points[c], 1))}
            for c, name in enumerate(classes) if c > 0}


def systems_of(fmt: str) -> list[str]:
    from pc2d.taxonomy import get_raw_system

    return [s for s in SYSTEMS if s in get_raw_system(fmt).targets]


def summarise(per_sequence: dict[str, SequenceCounts], fmt: str) -> dict[str, Any]:
    """The histogram file's content: per system, per sequence and per paper split of the dataset."""
    from pc2d.datasets.splits import splits

    groups = {k: [s for s in v if s in per_sequence] for k, v in splits(fmt).items() if k in PAPER_SPLITS}
    out: dict[str, Any] = {"format": fmt, "min_instance_points": MIN_INSTANCE_POINTS, "systems": {}}
    for system in systems_of(fmt):
        split_table = {}
        for name, seqs in groups.items():
            if seqs:
                total = SequenceCounts()
                for i, seq in enumerate(seqs):  # instance ids are per sequence: keep them apart
                    total.points.update(per_sequence[seq].points)
                    total.instances.update({(a, b + (i << 32)): n for (a, b), n in per_sequence[seq].instances.items()})
                split_table[name] = {"sequences": seqs, "classes": per_class(total, fmt, system)}
        out["systems"][system] = {
            "sequences": {s: per_class(c, fmt, system) for s, c in sorted(per_sequence.items())},
            "splits": split_table}
    return out


def floor_violations(hist: dict[str, Any], system: str, min_share: float = 0.002, min_instances: int = 10,
                     level: str = "sequences", skip: Iterable[str] = ()) -> list[str]:
    """Each (sequence or split, class) below the floors: a share of the labelled points, and instances for
    things. ``skip``: classes the world never writes (no floor can hold for them)."""
    problems = []
    for unit, entry in hist["systems"][system][level].items():
        classes = entry["classes"] if level == "splits" else entry
        for name, c in classes.items():
            if name in skip:
                continue
            if c["share"] < min_share:
                problems.append(f"{unit} {name}: {100 * c['share']:.3f} % of the labelled points")
            if name in THING_CLASSES and c["instances"] < min_instances:
                problems.append(f"{unit} {name}: {c['instances']} instances")
    return problems


def counts_path(root: Path, sequence: str) -> Path:
    """Where one sequence's counts are kept until the histogram file is written."""
    return root / "pc2d_histogram" / f"{sequence}.json"


def write_histogram(root: Path, fmt: str, sequences: list[str]) -> Path:
    """Gather the sequences' counts (written as each sequence finished) into the histogram file."""
    per_sequence = {s: SequenceCounts.from_json(json.loads(counts_path(root, s).read_text())) for s in sequences
                    if counts_path(root, s).exists()}
    write_json(root / FILE, summarise(per_sequence, fmt))
    return root / FILE
