"""Native LiDAR formats behind one interface: what the stages ask of a dataset, whatever its format.

A ``NativeFormat`` knows its layout on disk: ``open(root)`` gives the dataset (``Native``: its groups, the scans
of a group, a scan's points and ground-truth label file), and the format itself writes and finds prediction
trees (``prediction_path``, ``write_prediction``, ``read_label_file``, the per-scan side arrays of
``side_array_path``). The 3D data (``models3d.data``), the fusion's native outputs (``fusion.outputs``) and the
report ask ``get_format(name)`` and branch on no dataset name.

A group is a sequence (SemanticKITTI, SynLiDAR, a scan folder) or a nuScenes scene; a scan is a frame of a
sequence (``NNNNNN``) or a LiDAR sweep of a scene (its sample_data token). Prediction trees:
``<root>/sequences/XX/predictions/NNNNNN.label`` (uint32 raw ids) and, nuScenes,
``<root>/lidarseg/<split>/<token>_lidarseg.bin`` (uint8 raw lidarseg ids).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pc2d.errors import ConfigError, DataError


@dataclass(frozen=True)
class Scan:
    """One scan: its group (sequence or nuScenes scene), frame id (or sample_data token), position in the group."""

    group: str
    frame: str
    index: int = -1  # -1: not known (prediction trees need only the group and the frame)
    key_frame: bool = True  # nuScenes: a sample (labelled) rather than an intermediate sweep


class Native:
    """A dataset of one format at one root: its groups and scans, their points and ground-truth labels."""

    def groups(self) -> list[str]:
        """Every sequence / scene of the dataset, sorted."""
        raise NotImplementedError

    def scans(self, group: str, all_sweeps: bool = False) -> list[Scan]:
        """The scans of ``group`` (nuScenes: the key frames, every sweep with ``all_sweeps``)."""
        raise NotImplementedError

    def points(self, scan: Scan) -> np.ndarray:
        """(N, 4) float32 x, y, z, raw intensity in the sensor frame."""
        raise NotImplementedError

    def num_points(self, scan: Scan) -> int:
        """Points of a scan, from its file size where the format allows (no read)."""
        raise NotImplementedError

    def label_path(self, scan: Scan) -> Path | None:
        """The ground-truth label file of a scan (None: a nuScenes sweep between key frames)."""
        raise NotImplementedError

    def labels(self, scan: Scan) -> np.ndarray | None:
        """Raw ground-truth ids of a scan, or None when it has no labels."""
        raise NotImplementedError


class NativeFormat:
    """A native format: how to open a dataset of it and how its prediction trees are laid out."""

    name = ""
    labelled = True  # its datasets carry ground truth (a folder of the user's own scans does not)

    def open(self, root: str | Path, version: str | None = None) -> Native:
        """The dataset at ``root`` (``version``: the nuScenes table version, None: the one there)."""
        raise NotImplementedError

    def prediction_path(self, root: str | Path, scan: Scan, split: str = "test") -> Path:
        """Where a prediction (or pseudo-label) of ``scan`` goes in the tree ``root``."""
        raise NotImplementedError

    def write_prediction(self, root: str | Path, scan: Scan, raw: np.ndarray, split: str = "test") -> Path:
        """Write raw ids of ``scan`` into the tree ``root`` (atomically); returns the file."""
        raise NotImplementedError

    def read_label_file(self, path: Path, num_points: int, what: str = "labels") -> np.ndarray:
        """Raw semantic ids of a label or prediction file (``what``, for the error) of a scan with
        ``num_points`` points."""
        raise NotImplementedError

    def tree_groups(self, native: Native, root: str | Path, groups: list[str] | None) -> list[str]:
        """The groups to score in the prediction tree ``root``: ``groups``, or those it holds predictions of;
        a tree with files of scans the dataset does not have is refused (it is another dataset's)."""
        raise NotImplementedError

    def find_prediction(self, root: str | Path) -> Callable[[Scan], Path | None]:
        """Where an existing tree ``root`` holds each scan's prediction (None: it has none)."""
        return lambda scan: self.prediction_path(root, scan)

    def camera_frames(self, root: str | Path, version: str | None = None, groups: list[str] | None = None
                      ) -> list[tuple[Path, Path]]:
        """(camera image, 2D mask of raw ids) pairs of a dataset with the pc2d camera masks (the synthetic world
        writes them), of ``groups`` (None: all)."""
        raise DataError(root, f"{self.name} datasets have no camera masks")

    def side_array_path(self, root: str | Path, scan: Scan, name: str) -> Path:
        """A per-point array ``name`` (``pseudo_internal``, ``pseudo_confidence``) of ``scan`` beside its
        prediction in the tree ``root``."""
        raise NotImplementedError


class _Sequences(Native):
    def __init__(self, module, root: str | Path):  # type: ignore[no-untyped-def]
        self.module, self.root = module, root
        self._open: dict[str, object] = {}

    def sequence(self, group: str):  # type: ignore[no-untyped-def]
        """The format's ``Sequence`` reader of ``group`` (opened once)."""
        if group not in self._open:
            self._open[group] = self.module.Sequence(self.root, group)
        return self._open[group]

    def groups(self) -> list[str]:
        return self.module.sequence_names(self.root)

    def scans(self, group: str, all_sweeps: bool = False) -> list[Scan]:
        return [Scan(group, f, i) for i, f in enumerate(self.sequence(group).frames)]

    def points(self, scan: Scan) -> np.ndarray:
        return self.sequence(scan.group).points(scan.index)

    def num_points(self, scan: Scan) -> int:
        return self.sequence(scan.group).num_points(scan.index)

    def label_path(self, scan: Scan) -> Path | None:
        return self.sequence(scan.group).label_path(scan.index)

    def labels(self, scan: Scan) -> np.ndarray | None:
        return self.sequence(scan.group).labels(scan.index)


class SequenceFormat(NativeFormat):
    """SemanticKITTI, SynLiDAR and scan folders: sequences of numbered scans, ``.label`` files (uint32: semantic
    id in the low 16 bits)."""

    def __init__(self, name: str, labelled: bool = True, cameras: bool = False):
        self.name, self.labelled, self.cameras = name, labelled, cameras

    def open(self, root: str | Path, version: str | None = None) -> Native:
        from pc2d.datasets import sequence_module

        return _Sequences(sequence_module(self.name), root)

    def prediction_path(self, root: str | Path, scan: Scan, split: str = "test") -> Path:
        from pc2d.datasets.semantickitti import prediction_path

        return prediction_path(root, scan.group, scan.frame)

    def write_prediction(self, root: str | Path, scan: Scan, raw: np.ndarray, split: str = "test") -> Path:
        from pc2d.datasets.semantickitti import write_prediction

        return write_prediction(root, scan.group, scan.frame, raw)

    def read_label_file(self, path: Path, num_points: int, what: str = "labels") -> np.ndarray:
        from pc2d.datasets.semantickitti import read_labels

        return read_labels(path, num_points) & np.uint32(0xFFFF)

    def tree_groups(self, native: Native, root: str | Path, groups: list[str] | None) -> list[str]:
        from pc2d.datasets.semantickitti import prediction_path, sequence_names

        if groups is None:
            groups = sequence_names(root)
            if not groups:
                raise DataError(Path(root) / "sequences", "no prediction sequences")
        for group in groups:
            seq = native.sequence(group)  # type: ignore[attr-defined]
            folder = prediction_path(root, group, "x").parent
            frames = set(seq.frames)
            stray = sorted(p for p in folder.glob("*.label") if p.stem not in frames) if folder.is_dir() else []
            if stray:
                raise DataError(stray[0], f"a prediction for a scan that {seq.dir} does not have "
                                          f"({len(stray)} such file(s)); is --root the dataset these predictions "
                                          "are of?")
        return groups

    def side_array_path(self, root: str | Path, scan: Scan, name: str) -> Path:
        return Path(root) / "sequences" / scan.group / name / f"{scan.frame}.npy"

    def camera_frames(self, root: str | Path, version: str | None = None, groups: list[str] | None = None
                      ) -> list[tuple[Path, Path]]:
        """``sequences/XX/image_2/NNNNNN.png`` with ``image_2_labels/NNNNNN.png`` (raw SemanticKITTI ids)."""
        if not self.cameras:
            return super().camera_frames(root, version, groups)
        from pc2d.datasets.semantickitti import camera_masks

        return camera_masks(root, groups)


class _NuScenes(Native):
    def __init__(self, root: str | Path, version: str | None):
        from pc2d.datasets.nuscenes import NuScenesReader

        self.reader = NuScenesReader(root, version)
        self._sweeps: dict[str, object] = {}

    def groups(self) -> list[str]:
        return self.reader.scene_names()

    def scans(self, group: str, all_sweeps: bool = False) -> list[Scan]:
        out = []
        for i, sweep in enumerate(self.reader.sweeps(group)):
            self._sweeps[sweep.token] = sweep
            if sweep.is_key_frame or all_sweeps:
                out.append(Scan(group, sweep.token, i, bool(sweep.is_key_frame)))
        return out

    def points(self, scan: Scan) -> np.ndarray:
        return self.reader.points(self._sweeps[scan.frame])

    def num_points(self, scan: Scan) -> int:
        from pc2d.datasets.semantickitti import record_count

        return record_count(self._sweeps[scan.frame].path, 20, "5 float32")

    def label_path(self, scan: Scan) -> Path | None:
        return self.reader.label_path(self._sweeps[scan.frame])

    def labels(self, scan: Scan) -> np.ndarray | None:
        return self.reader.labels(self._sweeps[scan.frame])


class NuScenesFormat(NativeFormat):
    """nuScenes with lidarseg: scenes of LiDAR sweeps, labels on key frames (uint8 lidarseg ids)."""

    name = "nuscenes"

    def open(self, root: str | Path, version: str | None = None) -> Native:
        return _NuScenes(root, version)

    def prediction_path(self, root: str | Path, scan: Scan, split: str = "test") -> Path:
        from pc2d.datasets.nuscenes import lidarseg_path

        return lidarseg_path(root, scan.frame, split)

    def write_prediction(self, root: str | Path, scan: Scan, raw: np.ndarray, split: str = "test") -> Path:
        from pc2d.datasets.nuscenes import write_lidarseg

        return write_lidarseg(root, scan.frame, raw, split=split)

    def read_label_file(self, path: Path, num_points: int, what: str = "labels") -> np.ndarray:
        from pc2d.datasets.nuscenes import read_lidarseg

        return read_lidarseg(path, num_points, what)

    def tree_groups(self, native: Native, root: str | Path, groups: list[str] | None) -> list[str]:
        from pc2d.datasets.nuscenes import lidarseg_files

        found = lidarseg_files(root)
        reader = native.reader  # type: ignore[attr-defined]
        known = {sd["token"] for sd in reader.nusc.sample_data}
        stray = sorted(p for tok, p in found.items() if tok not in known)
        if stray:
            raise DataError(stray[0], f"a prediction for a sample_data token that {reader.root} does not have "
                                      f"({len(stray)} such file(s)); is --root the dataset these predictions are "
                                      "of?")
        if groups is None:
            groups = [s for s in native.groups() if any(scan.frame in found for scan in native.scans(s))]
            if not groups:
                raise DataError(Path(root) / "lidarseg", "no prediction matches a sample_data token of the dataset")
        return groups

    def find_prediction(self, root: str | Path) -> Callable[[Scan], Path | None]:
        """A tree's lidarseg files may sit under any ``lidarseg/<split>/``: indexed by token once."""
        from pc2d.datasets.nuscenes import lidarseg_files

        files = lidarseg_files(root)
        return lambda scan: files.get(scan.frame)

    def side_array_path(self, root: str | Path, scan: Scan, name: str) -> Path:
        return Path(root) / name / f"{scan.frame}.npy"

    def camera_frames(self, root: str | Path, version: str | None = None, groups: list[str] | None = None
                      ) -> list[tuple[Path, Path]]:
        """CAM_FRONT sample_data images with ``pc2d_camera_masks/<token>.png`` (raw lidarseg ids), every scene."""
        from pc2d.datasets.nuscenes import camera_masks, find_version

        return camera_masks(root, version or find_version(root))


FORMATS: dict[str, NativeFormat] = {f.name: f for f in (
    SequenceFormat("semantickitti", cameras=True), SequenceFormat("synlidar"), NuScenesFormat(),
    SequenceFormat("folder", labelled=False))}


def get_format(name: str) -> NativeFormat:
    """The native format called ``name``."""
    if name not in FORMATS:
        raise ConfigError(f"unknown dataset format {name!r}; known: {', '.join(FORMATS)}")
    return FORMATS[name]
