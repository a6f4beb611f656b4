"""The prepared-scene folder: the artifact every later stage reads.

A scene is a set of consecutive scans registered into one frame (the first scan's sensor frame). Layout::

    <scene>/
      meta.json          dataset, name, sequence, scan ids, crop + equalisation settings, counts, version
      points.npy         (N, 3) float32   xyz in the scene frame (kept points only)
      intensity.npy      (N,)   float32   equalised intensity in [0, 1]
      labels.npy         (N,)   int32     raw label id of the source dataset (its "unlabelled" id if none)
      label_source.npy   (N,)   uint8     0 none, 1 annotated, 2 propagated (nuScenes sweeps)
      scan_index.npy     (N,)   int32     index of the point's scan in meta["scans"]
      point_index.npy    (N,)   int32     index of the point inside its original scan file
      scan_sizes.npy     (F,)   int64     number of points of each original scan (cropped ones included)
      poses.npy          (F, 4, 4) float64  scan sensor frame -> scene frame
      normals.npy        (N, 3) float32   unit normals oriented toward the sensor origin
      rgb.npy            (N, 3) uint8     optional camera colour

All arrays are plain ``.npy`` so that ``np.load(..., mmap_mode='r')`` maps them without reading. The sensor
origin of every point is ``poses[scan_index, :3, 3]`` (relative to the scene frame).

``rgb`` is the camera colour of the point (SemanticKITTI image_2 / nuScenes: the first of the ``colour_cameras``
that sees it, CAM_FRONT first; depth test margin 0.5 m); points no camera saw get grey = intensity x 255.
``label_source`` is 1 for every point of an annotated scan, 0 for scans without labels (``labels`` then holds
the raw "unlabelled" id), 2 for nuScenes sweep points that got the K-NN majority label of the key-frame points.

``meta.json`` written by ``pc2d prepare`` holds: ``dataset``, ``name`` (``<seq>_<start:06d>_<end:06d>`` or the
nuScenes scene name), ``sequence``, ``scans`` (frame ids, or nuScenes sample_data tokens, in scan_index
order), ``frames`` ([start, end] of the scene's own scans), ``extension`` (per scan: an extension scan outside
start..end; SemanticKITTI/SynLiDAR), ``key_frame`` and ``timestamps_us`` (nuScenes), ``crop``
(radius_close, box_far, in the sensor frame), ``equalisation``, ``normals``, ``propagation`` (nuScenes),
``calib`` (SemanticKITTI: Tr and P2 as 4x4 lists), ``counts``, ``source_root``, ``config`` (the full
PrepareConfig), plus ``num_points``, ``num_scans`` and ``version`` (pc2d) added by ``write_scene``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from pc2d import __version__
from pc2d.errors import DataError
from pc2d.io import atomic_path

REQUIRED = ("points", "intensity", "labels", "label_source", "scan_index", "point_index", "scan_sizes", "poses")
OPTIONAL = ("normals", "rgb")
DTYPES = {
    "points": np.float32,
    "intensity": np.float32,
    "labels": np.int32,
    "label_source": np.uint8,
    "scan_index": np.int32,
    "point_index": np.int32,
    "scan_sizes": np.int64,
    "poses": np.float64,
    "normals": np.float32,
    "rgb": np.uint8,
}


@dataclass
class Scene:
    """A prepared scene on disk; arrays are memory-mapped on first access."""

    root: Path
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, root: str | Path) -> "Scene":
        """Open a scene folder (checks that it is complete)."""
        root = Path(root)
        meta_path = root / "meta.json"
        if not meta_path.exists():
            raise DataError(root, "not a prepared scene (meta.json missing)")
        try:
            meta = json.loads(meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise DataError(meta_path, f"not readable JSON ({e}); prepare the scene again") from None
        scene = cls(root=root, meta=meta)
        scene.check_lengths()
        return scene

    def check_lengths(self) -> None:
        """Every array is readable and has a row per point (per scan for scan_sizes and poses): a truncated or
        foreign file is named here, not deep inside a later stage. Reads the ``.npy`` headers only."""
        n = self.meta.get("num_points")
        for name in [*REQUIRED, *(o for o in OPTIONAL if self.has(o))]:
            rows = len(self.array(name))
            expected = len(self.array("poses")) if name == "scan_sizes" else n
            if name != "poses" and expected is not None and rows != expected:
                raise DataError(self.root / f"{name}.npy", f"has {rows} rows, the scene has {expected}; "
                                                           "prepare the scene again")

    def array(self, name: str) -> np.ndarray:
        """Memory-map one array of the scene."""
        path = self.root / f"{name}.npy"
        if not path.exists():
            raise DataError(path, "missing from the scene folder")
        try:
            return np.load(path, mmap_mode="r")
        except (ValueError, EOFError) as e:
            raise DataError(path, f"not a readable .npy array (truncated or corrupt?): {e}; prepare the scene "
                                  "again") from None

    def has(self, name: str) -> bool:
        """Whether the optional array ``name`` exists."""
        return (self.root / f"{name}.npy").exists()

    @property
    def name(self) -> str:
        return str(self.meta.get("name", self.root.name))

    @property
    def dataset(self) -> str:
        return str(self.meta["dataset"])

    @property
    def scans(self) -> list[str]:
        """Identifiers of the original scans (SemanticKITTI/SynLiDAR: frame ids; nuScenes: sample_data tokens)."""
        return list(self.meta["scans"])

    @cached_property
    def points(self) -> np.ndarray:
        return self.array("points")

    @cached_property
    def intensity(self) -> np.ndarray:
        return self.array("intensity")

    @cached_property
    def labels(self) -> np.ndarray:
        return self.array("labels")

    @cached_property
    def label_source(self) -> np.ndarray:
        return self.array("label_source")

    @cached_property
    def scan_index(self) -> np.ndarray:
        return self.array("scan_index")

    @cached_property
    def point_index(self) -> np.ndarray:
        return self.array("point_index")

    @cached_property
    def scan_sizes(self) -> np.ndarray:
        return self.array("scan_sizes")

    @cached_property
    def poses(self) -> np.ndarray:
        return self.array("poses")

    @cached_property
    def normals(self) -> np.ndarray:
        return self.array("normals")

    @cached_property
    def rgb(self) -> np.ndarray:
        return self.array("rgb")

    @property
    def num_points(self) -> int:
        return int(self.points.shape[0])

    def sensor_origins(self) -> np.ndarray:
        """(N, 3) float32 sensor position, in the scene frame, of the scan that captured each point."""
        return self.poses[:, :3, 3].astype(np.float32)[np.asarray(self.scan_index)]

    def scan_values(self, values: np.ndarray, scan: int, fill: Any = 0) -> np.ndarray:
        """Scatter per-scene-point ``values`` back to every point of original scan ``scan`` (cropped -> fill)."""
        values = np.asarray(values)
        out = np.full((int(self.scan_sizes[scan]),) + values.shape[1:], fill, dtype=values.dtype)
        sel = np.asarray(self.scan_index) == scan
        out[np.asarray(self.point_index)[sel]] = values[sel]
        return out


def scene_folders(root: str | Path) -> list[Path]:
    """The complete scene folders directly under ``root``, sorted; hidden and temporary ones
    (``.NAME.tmp-PID`` of an interrupted write) are never scenes."""
    root = Path(root)
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if not p.name.startswith(".") and is_complete(p))


def is_complete(root: str | Path) -> bool:
    """A scene folder exists and is complete (used to skip finished work on a re-run)."""
    root = Path(root)
    return (root / "meta.json").exists() and all((root / f"{n}.npy").exists() for n in REQUIRED)


def write_scene(root: str | Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Scene:
    """Write a scene folder atomically (all of it or nothing), checking names, dtypes and lengths."""
    root = Path(root)
    missing = [n for n in REQUIRED if n not in arrays]
    if missing:
        raise ValueError(f"write_scene: missing arrays {missing}")
    n = len(arrays["points"])
    for name, a in arrays.items():
        if name not in DTYPES:
            raise ValueError(f"write_scene: unknown array {name!r}")
        if name not in ("scan_sizes", "poses") and len(a) != n:
            raise ValueError(f"write_scene: {name} has {len(a)} rows, points has {n}")
    meta = {**meta, "num_points": n, "num_scans": int(len(arrays["poses"])), "version": __version__}
    meta.setdefault("name", root.name)
    with atomic_path(root) as tmp:
        tmp.mkdir(parents=True)
        for name, a in arrays.items():
            np.save(tmp / f"{name}.npy", np.ascontiguousarray(a, dtype=DTYPES[name]))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, default=_default) + "\n")
    return Scene.load(root)


def _default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
