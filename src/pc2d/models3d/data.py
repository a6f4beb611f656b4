"""Single scans of SemanticKITTI / SynLiDAR / nuScenes / a scan folder with the taxonomy applied, and the training batches.

Labels come from the ground truth (``labels="gt"``) or from a pseudo-label tree in the dataset's native layout
(``labels=<root>``: ``<root>/sequences/XX/predictions/NNNNNN.label`` or
``<root>/lidarseg/<split>/<token>_lidarseg.bin``),
as ``pc2d pseudo-label`` and ``pc2d predict`` write them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.errors import DataError, warn
from pc2d.models3d.augment import augment
from pc2d.models3d.config import DataConfig, SelfTrainConfig, Train3DConfig, run_batch_size
from pc2d.models3d.selection import class_thresholds, select
from pc2d.models3d.voxelize import collate, make_sample, normalise_intensity
from pc2d.taxonomy import get_mapping, get_system


@dataclass(frozen=True)
class ScanRef:
    """One scan: its sequence (or nuScenes scene) and frame id (or sample_data token)."""

    group: str
    frame: str
    index: int  # position in the sequence / in the scene's sweep list


class ScanSource:
    """The scans a run uses, read on demand: ``points(i)``, ``labels(i)`` (internal ids), ``write_labels``."""

    def __init__(self, cfg: DataConfig, require_labels: bool):
        self.cfg = cfg
        self.mapping = get_mapping(cfg.dataset, cfg.taxonomy)
        self.num_classes = get_system(cfg.taxonomy).num_classes
        self.pseudo = None if cfg.labels == "gt" else Path(cfg.labels)
        if self.pseudo is not None and not self.pseudo.is_dir():
            raise DataError(self.pseudo, "pseudo-label root not found")
        self.nusc = None
        self._sweeps: dict[str, Any] = {}
        if cfg.dataset == "nuscenes":
            self._open_nuscenes()
        else:
            self._open_kitti()
        self._pseudo_files = self._index_pseudo()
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

    def _open_kitti(self) -> None:
        from pc2d.datasets import sequence_module

        reader = sequence_module(self.cfg.dataset)
        groups = self._groups(reader.sequence_names(self.cfg.root))
        self.seqs = {g: reader.Sequence(self.cfg.root, g) for g in groups}
        self.refs = [ScanRef(g, f, i) for g, s in self.seqs.items() for i, f in enumerate(s.frames)]

    def _open_nuscenes(self) -> None:
        from pc2d.datasets.nuscenes import NuScenesReader

        self.nusc = NuScenesReader(self.cfg.root, self.cfg.nuscenes_version or None)
        self.refs = []
        for g in self._groups(self.nusc.scene_names()):
            for i, sw in enumerate(self.nusc.sweeps(g)):
                if sw.is_key_frame or self.cfg.all_sweeps:
                    self._sweeps[sw.token] = sw
                    self.refs.append(ScanRef(g, sw.token, i))

    def _index_pseudo(self) -> dict[str, Path]:
        """nuScenes pseudo-labels may sit under any ``lidarseg/<split>/``: index them by token once."""
        if self.pseudo is None or self.nusc is None:
            return {}
        return {p.name[: -len("_lidarseg.bin")]: p for p in (self.pseudo / "lidarseg").glob("*/*_lidarseg.bin")}

    def _pseudo_thresholds(self) -> np.ndarray:
        """Per-class confidences that keep each class's ``pseudo_top_p`` most confident pseudo-labels."""
        conf = [self._pseudo_array(ref, "pseudo_confidence") for ref in self.refs]
        ids = [self._pseudo_array(ref, "pseudo_internal").astype(np.int64) for ref in self.refs]
        rule = SelfTrainConfig(mode="top_p", top_p=self.cfg.pseudo_top_p)
        return class_thresholds(np.concatenate(conf), np.concatenate(ids), self.num_classes, rule)

    def _pseudo_array(self, ref: ScanRef, folder: str) -> np.ndarray:
        """A per-point array ``pc2d pseudo-label`` wrote beside a scan's labels (``pseudo_internal`` ids or
        ``pseudo_confidence``)."""
        assert self.pseudo is not None
        base = self.pseudo if self.nusc is not None else self.pseudo / "sequences" / ref.group
        path = base / folder / f"{ref.frame}.npy"
        if not path.exists():
            raise DataError(path, "missing: data.pseudo_top_p needs the confidences of `pc2d pseudo-label`")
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

    def num_points(self, ref: ScanRef) -> int:
        """Points of a scan from its file size (no read)."""
        if self.nusc is not None:
            from pc2d.datasets.semantickitti import record_count

            return record_count(self._sweeps[ref.frame].path, 20, "5 float32")
        return self.seqs[ref.group].num_points(ref.index)

    def label_file(self, ref: ScanRef) -> Path | None:
        """The file holding the labels a run reads for ``ref`` (None: nuScenes GT of a non-key frame)."""
        if self.nusc is not None:
            if self.pseudo is not None:
                return self._pseudo_files.get(ref.frame)
            return self.nusc.label_path(self._sweeps[ref.frame])
        if self.pseudo is not None:
            return self.seqs[ref.group].prediction_path(ref.index, self.pseudo)
        return self.seqs[ref.group].label_path(ref.index)

    def has_labels(self, ref: ScanRef) -> bool:
        path = self.label_file(ref)
        return path is not None and path.exists()

    def points(self, i: int) -> np.ndarray:
        """(N, 4) float32 x, y, z, raw intensity of scan ``i`` in its sensor frame."""
        ref = self.refs[i]
        if self.nusc is not None:
            return self.nusc.points(self._sweeps[ref.frame])
        return self.seqs[ref.group].points(ref.index)

    def labels(self, i: int, num_points: int) -> np.ndarray:
        """(N,) int64 internal ids of scan ``i`` (0 = ignore)."""
        from pc2d.datasets.semantickitti import read_labels

        path = self.label_file(self.refs[i])
        if path is None or not path.exists():
            raise DataError(path or self.cfg.root, "no labels for this scan")
        if self.nusc is not None:
            raw = np.fromfile(path, dtype=np.uint8)
            if raw.size != num_points:
                raise DataError(path, f"has {raw.size} labels but the sweep has {num_points} points")
        else:
            raw = read_labels(path, num_points) & np.uint32(0xFFFF)
        labels = self.mapping(raw, path=path)
        if self.thresholds is None:
            return labels
        confidence = self._pseudo_array(self.refs[i], "pseudo_confidence")
        if confidence.size != labels.size:
            raise DataError(path, f"has {labels.size} labels but {confidence.size} pseudo-label confidences")
        return select(confidence, labels, self.thresholds)

    def write_labels(self, i: int, ids: np.ndarray, root: str | Path, split: str = "test") -> Path:
        """Write internal ids of scan ``i`` as native raw ids under ``root`` (prediction / pseudo-label tree)."""
        raw = self.mapping.inverse[np.asarray(ids, dtype=np.int64)]
        ref = self.refs[i]
        if self.nusc is not None:
            from pc2d.datasets.nuscenes import write_lidarseg

            return write_lidarseg(root, ref.frame, raw, split=split)
        from pc2d.datasets.semantickitti import write_prediction

        return write_prediction(root, ref.group, ref.frame, raw)

    def output_path(self, i: int, root: str | Path, split: str = "test") -> Path:
        """Where ``write_labels`` puts scan ``i``."""
        ref = self.refs[i]
        if self.nusc is not None:
            from pc2d.datasets.nuscenes import lidarseg_path

            return lidarseg_path(root, ref.frame, split)
        return self.seqs[ref.group].prediction_path(ref.index, root)

    def intensity(self, points: np.ndarray) -> np.ndarray:
        return normalise_intensity(points[:, 3], self.cfg.intensity)


class TrainBatches:
    """Item ``it`` = the collated batch of training iteration ``it`` for one rank: fully determined by
    (seed, it, rank), so a resumed run sees exactly the batches the uninterrupted run would have seen."""

    def __init__(self, source: ScanSource, cfg: Train3DConfig, rank: int = 0, world: int = 1):
        self.source, self.cfg, self.rank, self.world = source, cfg, rank, world

    def indices(self, it: int) -> list[int]:
        """Scan indices of iteration ``it`` on this rank: a fresh permutation of all scans every epoch."""
        n, b = len(self.source), run_batch_size(self.cfg)
        out = []
        for j in range(b):
            s = (it * self.world + self.rank) * b + j
            perm = np.random.default_rng([self.cfg.seed, s // n]).permutation(n)
            out.append(int(perm[s % n]))
        return out

    def sample(self, i: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        pts = self.source.points(i)
        labels = self.source.labels(i, len(pts))
        d = self.cfg.data
        if d.max_points and len(pts) > d.max_points:
            keep = np.sort(rng.choice(len(pts), d.max_points, replace=False))
            pts, labels = pts[keep], labels[keep]
        xyz = augment(pts[:, :3], self.cfg.augment, rng)
        return make_sample(xyz, self.source.intensity(pts), labels, d.voxel_size, d.features,
                           self.source.num_classes)

    def __getitem__(self, it: int) -> dict[str, object]:
        rng = np.random.default_rng([self.cfg.seed, it, self.rank, 1])
        return collate([self.sample(i, rng) for i in self.indices(it)])

    def __len__(self) -> int:  # the DataLoader asks; iteration count is set by the sampler
        return 2**62
