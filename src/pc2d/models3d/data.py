"""Single scans of SemanticKITTI / SynLiDAR / nuScenes / a scan folder with the taxonomy applied, and the training batches.

Labels come from the ground truth (``labels="gt"``) or from a pseudo-label tree in the dataset's native layout
(``labels=<root>``: ``<root>/sequences/XX/predictions/NNNNNN.label`` or
``<root>/lidarseg/<split>/<token>_lidarseg.bin``),
as ``pc2d pseudo-label`` and ``pc2d predict`` write them.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pc2d.errors import DataError, warn
from pc2d.formats import Scan
from pc2d.models3d.augment import augment
from pc2d.models3d.config import DataConfig, SelfTrainConfig, Train3DConfig, run_batch_size
from pc2d.models3d.selection import class_thresholds, select
from pc2d.models3d.voxelize import collate, make_sample, normalise_intensity, rows_summing_to_one
from pc2d.taxonomy import get_mapping, get_system


class ScanSource:
    """The scans a run uses, read on demand: ``points(i)``, ``labels(i)`` (internal ids), ``write_labels``."""

    def __init__(self, cfg: DataConfig, require_labels: bool):
        from pc2d.formats import get_format

        self.cfg = cfg
        self.mapping = get_mapping(cfg.dataset, cfg.taxonomy)
        self.num_classes = get_system(cfg.taxonomy).num_classes
        self.pseudo = None if cfg.labels == "gt" else Path(cfg.labels)
        if self.pseudo is not None and not self.pseudo.is_dir():
            raise DataError(self.pseudo, "pseudo-label root not found")
        self.format = get_format(cfg.dataset)
        self.native = self.format.open(cfg.root, cfg.nuscenes_version or None)
        self.refs = [scan for g in self._groups(self.native.groups())
                     for scan in self.native.scans(g, cfg.all_sweeps)]
        self._pseudo_file = None if self.pseudo is None else self.format.find_prediction(self.pseudo)
        if require_labels:
            self.refs = [r for r in self.refs if self.has_labels(r)]
            self._drop_empty()
            if not self.refs:
                where = self.pseudo if self.pseudo is not None else Path(cfg.root)
                raise DataError(where, f"no labelled scan with points in the selected {cfg.dataset} "
                                       "sequences/scenes")
        self.thresholds = self._pseudo_thresholds() if self.pseudo is not None and cfg.pseudo_top_p > 0 else None

    # ------------------------------------------------------------------ opening
    def _groups(self, available: list[str]) -> list[str]:
        if self.cfg.sequences:
            missing = sorted(set(self.cfg.sequences) - set(available))
            if missing:
                raise DataError(self.cfg.root, f"sequences/scenes not in the dataset: {', '.join(missing)}")
            return list(self.cfg.sequences)
        if self.cfg.split == "all":
            return available
        from pc2d.datasets.splits import get_split

        wanted = set(get_split(self.cfg.dataset, self.cfg.split))
        chosen = [g for g in available if g in wanted]
        if not chosen:
            raise DataError(self.cfg.root, f"holds no {self.cfg.dataset} {self.cfg.split}-split sequence/scene "
                                           f"(it has: {', '.join(available[:8]) or 'none'}); pass another "
                                           "--split, --split all or --sequences")
        return chosen

    def _pseudo_thresholds(self) -> np.ndarray:
        """Per-class confidences that keep each class's ``pseudo_top_p`` most confident pseudo-labels."""
        conf = [self._pseudo_array(ref, "pseudo_confidence") for ref in self.refs]
        ids = [self._pseudo_array(ref, "pseudo_internal").astype(np.int64) for ref in self.refs]
        rule = SelfTrainConfig(mode="top_p", top_p=self.cfg.pseudo_top_p)
        return class_thresholds(np.concatenate(conf), np.concatenate(ids), self.num_classes, rule)

    def _pseudo_array(self, ref: Scan, folder: str) -> np.ndarray:
        """A per-point array ``pc2d pseudo-label`` wrote beside a scan's labels (``pseudo_internal`` ids,
        ``pseudo_confidence`` or ``pseudo_distribution``)."""
        assert self.pseudo is not None
        path = self.format.side_array_path(self.pseudo, ref, folder)
        if not path.exists():
            need = ("data.pseudo_target=distribution needs the distributions `pc2d pseudo-label` writes with "
                    "fusion.write_distributions=true") if folder == "pseudo_distribution" else (
                    "data.pseudo_top_p and data.pseudo_weight need the confidences of `pc2d pseudo-label`")
            raise DataError(path, f"missing: {need}")
        return np.load(path)

    def _drop_empty(self) -> None:
        """Training never sees a scan without points (sparse convolutions fail on it): skip them, and say so."""
        empty = [r for r in self.refs if self.num_points(r) == 0]
        if empty:
            warn(self.cfg.root, f"skipped {len(empty)} scan(s) without points, e.g. {empty[0].group}/"
                                f"{empty[0].frame}")
            drop = set(empty)
            self.refs = [r for r in self.refs if r not in drop]

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return len(self.refs)

    def num_points(self, ref: Scan) -> int:
        """Points of a scan from its file size (no read)."""
        return self.native.num_points(ref)

    def label_file(self, ref: Scan) -> Path | None:
        """The file holding the labels a run reads for ``ref`` (None: nuScenes GT of a non-key frame)."""
        if self._pseudo_file is not None:
            return self._pseudo_file(ref)
        return self.native.label_path(ref)

    def has_labels(self, ref: Scan) -> bool:
        path = self.label_file(ref)
        return path is not None and path.exists()

    def points(self, i: int) -> np.ndarray:
        """(N, 4) float32 x, y, z, raw intensity of scan ``i`` in its sensor frame."""
        return self.native.points(self.refs[i])

    def labels(self, i: int, num_points: int) -> np.ndarray:
        """(N,) int64 internal ids of scan ``i`` (0 = ignore)."""
        path = self.label_file(self.refs[i])
        if path is None or not path.exists():
            raise DataError(path or self.cfg.root, "no labels for this scan")
        labels = self.mapping(self.format.read_label_file(path, num_points), path=path)
        if self.thresholds is None:
            return labels
        return select(self.confidence(i, num_points), labels, self.thresholds)

    def confidence(self, i: int, num_points: int) -> np.ndarray:
        """(N,) float32 fused confidences of scan ``i``'s pseudo-labels (``pseudo_confidence``)."""
        confidence = self._pseudo_array(self.refs[i], "pseudo_confidence")
        if confidence.size != num_points:
            raise DataError(self.label_file(self.refs[i]) or self.cfg.root,
                            f"has {num_points} points but {confidence.size} pseudo-label confidences")
        return confidence.astype(np.float32)

    def weights(self, i: int, num_points: int) -> np.ndarray:
        """(N,) float32 loss weights of scan ``i``'s labels (``data.pseudo_weight=confidence``): a pseudo-label's
        confidence, 1 for ground truth."""
        if self.pseudo is None:
            return np.ones(num_points, np.float32)
        return self.confidence(i, num_points)

    def targets(self, i: int, labels: np.ndarray) -> np.ndarray:
        """(N, C) float32 soft targets of scan ``i`` with internal ``labels`` (``data.pseudo_target``): a
        pseudo-label's fused distribution over the classes other than 0, summing to 1; the one-hot label for
        ground truth; zero where the label is 0 (ignored)."""
        n, c = len(labels), self.num_classes
        if self.pseudo is None:
            out = np.zeros((n, c), np.float32)
            out[np.arange(n), labels] = 1.0
        else:
            out = self._pseudo_array(self.refs[i], "pseudo_distribution").astype(np.float32)
            if out.shape != (n, c):
                raise DataError(self.format.side_array_path(self.pseudo, self.refs[i], "pseudo_distribution"),
                                f"holds distributions of shape {out.shape}, the scan has {n} points and the "
                                f"taxonomy {c} classes")
        out[:, 0] = 0.0
        out[labels == 0] = 0.0
        return rows_summing_to_one(out)

    def write_labels(self, i: int, ids: np.ndarray, root: str | Path, split: str = "test") -> Path:
        """Write internal ids of scan ``i`` as native raw ids under ``root`` (prediction / pseudo-label tree)."""
        raw = self.mapping.inverse[np.asarray(ids, dtype=np.int64)]
        return self.format.write_prediction(root, self.refs[i], raw, split)

    def output_path(self, i: int, root: str | Path, split: str = "test") -> Path:
        """Where ``write_labels`` puts scan ``i``."""
        return self.format.prediction_path(root, self.refs[i], split)

    def intensity(self, points: np.ndarray) -> np.ndarray:
        return normalise_intensity(points[:, 3], self.cfg.intensity)


class TrainBatches:
    """Item ``it`` = the collated batch of training iteration ``it`` for one rank: fully determined by
    (seed, it, rank), so a resumed run sees exactly the batches the uninterrupted run would have seen. With a
    ``mix`` source, ``cfg.mix.scans_per_batch`` scans of every batch come from it (fine-tuning only)."""

    def __init__(self, source: ScanSource, cfg: Train3DConfig, rank: int = 0, world: int = 1,
                 mix: ScanSource | None = None):
        self.cfg, self.rank, self.world = cfg, rank, world
        batch = run_batch_size(cfg)
        n_mix = cfg.mix.scans_per_batch(batch) if mix is not None else 0
        self.parts = [(source, batch - n_mix)] + ([(mix, n_mix)] if n_mix else [])
        self.source = source
        # soft targets for every part when the run's own scans are pseudo-labelled with distributions
        self.soft = source.pseudo is not None and cfg.data.pseudo_target == "distribution"

    def indices(self, it: int) -> list[tuple[int, int]]:
        """(part, scan index) of iteration ``it`` on this rank: per part (the run's scans, then the mixed-in
        ones), a fresh permutation of all its scans every epoch."""
        out = []
        for part, (src, b) in enumerate(self.parts):
            n = len(src)
            for j in range(b):
                s = (it * self.world + self.rank) * b + j
                key = [self.cfg.seed, s // n] if part == 0 else [self.cfg.seed, s // n, part]
                out.append((part, int(np.random.default_rng(key).permutation(n)[s % n])))
        return out

    def sample(self, part: int, i: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        src = self.parts[part][0]
        pts = src.points(i)
        labels = src.labels(i, len(pts))
        d = self.cfg.data
        weights = src.weights(i, len(pts)) if d.pseudo_weight != "none" else None
        targets = src.targets(i, labels) if self.soft else None
        if d.max_points and len(pts) > d.max_points:
            keep = np.sort(rng.choice(len(pts), d.max_points, replace=False))
            pts, labels = pts[keep], labels[keep]
            weights = None if weights is None else weights[keep]
            targets = None if targets is None else targets[keep]
        xyz = augment(pts[:, :3], self.cfg.augment, rng)
        return make_sample(xyz, src.intensity(pts), labels, d.voxel_size, d.features, src.num_classes, weights,
                           targets)

    def __getitem__(self, it: int) -> dict[str, object]:
        rng = np.random.default_rng([self.cfg.seed, it, self.rank, 1])
        return collate([self.sample(part, i, rng) for part, i in self.indices(it)])

    def __len__(self) -> int:  # the DataLoader asks; iteration count is set by the sampler
        return 2**62


def mix_source(cfg: Train3DConfig) -> ScanSource | None:
    """The labelled scans ``cfg.mix`` mixes into fine-tuning batches (None when off or when pre-training), read
    with the run's voxel size, features, intensity rule and taxonomy."""
    m = cfg.mix
    if not cfg.init or m.scans_per_batch(run_batch_size(cfg)) == 0:
        return None
    data = replace(cfg.data, dataset=m.dataset, root=m.root, split=m.split, sequences=list(m.sequences), labels="gt",
                   pseudo_top_p=0.0, nuscenes_version="", all_sweeps=False)
    return ScanSource(data, require_labels=True)
