"""nuScenes native format read through the official devkit (the synthetic world writes it: ``sim.nuscenes_writer``).

A dataset holds the official release's tables with nuScenes-lidarseg merged in (``<root>/<version>/*.json``,
``samples|sweeps/LIDAR_TOP/*.pcd.bin``, ``lidarseg/<version>/<sample_data_token>_lidarseg.bin``) and, written by
the synthetic world, ``pc2d_camera_masks/<camera sample_data token>.png`` (per-pixel raw lidarseg ids).

Predictions and pseudo-labels go in a parallel tree: ``<pred>/lidarseg/<split>/<sample_data_token>_lidarseg.bin``
(uint8 raw lidarseg ids), the layout of the devkit's lidarseg evaluation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pc2d.datasets.semantickitti import check_finite, record_count
from pc2d.errors import DataError
from pc2d.io import write_bytes

LIDAR = "LIDAR_TOP"
TABLES = ("attribute", "calibrated_sensor", "category", "ego_pose", "instance", "log", "map", "sample",
          "sample_annotation", "sample_data", "scene", "sensor", "visibility")
MASK_DIR = "pc2d_camera_masks"


@dataclass(frozen=True)
class CameraMount:
    """How a nuScenes camera is mounted, roughly: its yaw and its focal length relative to CAM_FRONT's."""

    yaw_deg: float  # about the ego's up axis from straight ahead, left positive
    focal_scale: float = 1.0


# The six cameras of the release in the authors' colour priority (CAM_FRONT first: where cameras overlap, a point
# keeps the first one's colour), with their approximate mounting; CAM_BACK's lens is wider (fx ~809 px, ~1266)
CAMERAS: dict[str, CameraMount] = {
    "CAM_FRONT": CameraMount(0.0),
    "CAM_FRONT_LEFT": CameraMount(55.0),
    "CAM_FRONT_RIGHT": CameraMount(-55.0),
    "CAM_BACK": CameraMount(180.0, 0.64),
    "CAM_BACK_LEFT": CameraMount(110.0),
    "CAM_BACK_RIGHT": CameraMount(-110.0),
}


@dataclass(frozen=True)
class SweepInfo:
    """A LIDAR_TOP sample_data as the reader returns it."""

    token: str
    path: Path
    timestamp_us: int
    is_key_frame: bool
    lidar_to_world: np.ndarray  # (4, 4) float64: sensor -> ego -> global


@dataclass(frozen=True)
class CameraInfo:
    """A camera sample_data: image, pose and intrinsics, and the pc2d mask path (None if not written)."""

    token: str
    path: Path
    timestamp_us: int
    is_key_frame: bool
    camera_to_world: np.ndarray  # (4, 4) float64
    intrinsic: np.ndarray  # (3, 3)
    width: int
    height: int
    mask_path: Path | None


def pose_to_matrix(translation: list[float], rotation: list[float]) -> np.ndarray:
    """(translation, quaternion [w,x,y,z]) -> (4, 4) float64 (what the devkit's Quaternion does)."""
    from pyquaternion import Quaternion

    m = np.eye(4)
    m[:3, :3] = Quaternion(rotation).rotation_matrix
    m[:3, 3] = translation
    return m


def write_lidarseg(pred_root: str | Path, sample_data_token: str, labels: np.ndarray, split: str = "test") -> Path:
    """Write one sweep's predicted (or pseudo-) labels as uint8 raw lidarseg ids; returns the file written."""
    labels = np.asarray(labels)
    if labels.size and (labels.min() < 0 or labels.max() > 255):
        raise ValueError("lidarseg ids must lie in 0..255")
    path = lidarseg_path(pred_root, sample_data_token, split)
    write_bytes(path, labels.astype(np.uint8).tobytes())
    return path


def read_lidarseg(path: str | Path, num_points: int, what: str = "labels") -> np.ndarray:
    """(N,) uint8 raw lidarseg ids of a label or prediction file (``what``, for the error) of an N-point sweep."""
    raw = np.fromfile(path, dtype=np.uint8)
    if raw.size != num_points:
        raise DataError(path, f"has {raw.size} {what} but the sweep has {num_points} points")
    return raw


def lidarseg_files(pred_root: str | Path) -> dict[str, Path]:
    """sample_data token -> file of a tree's ``lidarseg/<split>/<token>_lidarseg.bin`` (any split); a token in two
    splits is refused."""
    found: dict[str, Path] = {}
    for p in sorted((Path(pred_root) / "lidarseg").glob("*/*_lidarseg.bin")):
        tok = p.name[: -len("_lidarseg.bin")]
        if tok in found:
            raise DataError(p, f"a second prediction for {tok} (also in {found[tok].parent.name}/)")
        found[tok] = p
    return found


def lidarseg_path(pred_root: str | Path, sample_data_token: str, split: str = "test") -> Path:
    """``<pred>/lidarseg/<split>/<sample_data_token>_lidarseg.bin`` (the devkit's results layout)."""
    return Path(pred_root) / "lidarseg" / split / f"{sample_data_token}_lidarseg.bin"


def find_version(root: str | Path) -> str:
    """The single ``v1.0-*`` table folder of a dataset root (error if none or several)."""
    root = Path(root)
    found = sorted(p.name for p in root.glob("v1.0-*") if p.is_dir()) if root.is_dir() else []
    if len(found) != 1:
        raise DataError(root, f"expected one v1.0-* table folder, found {found or 'none'}; pass the version")
    return found[0]


class NuScenesReader:
    """A nuScenes dataset read through the official devkit: scenes, LIDAR_TOP sweeps, poses, lidarseg labels."""

    def __init__(self, root: str | Path, version: str | None = None):
        self.root = Path(root)
        self.version = version or find_version(self.root)
        self._check_layout()
        from nuscenes.nuscenes import NuScenes

        try:
            self.nusc = NuScenes(version=self.version, dataroot=str(self.root), verbose=False)
        except (AssertionError, KeyError, OSError, json.JSONDecodeError) as e:
            raise DataError(self.root, f"the nuScenes devkit cannot load it: {e}") from e
        self._label_files = {r["sample_data_token"]: r["filename"] for r in self.nusc.lidarseg}

    def _check_layout(self) -> None:
        """The top user complaint: lidarseg is a separate download that must be merged into the base dataset."""
        tables = self.root / self.version
        if not tables.is_dir():
            raise DataError(tables, "nuScenes table folder not found")
        missing = [t for t in TABLES if not (tables / f"{t}.json").exists()]
        if missing:
            raise DataError(tables, f"missing nuScenes tables: {', '.join(missing)}")
        if not (tables / "lidarseg.json").exists() or not (self.root / "lidarseg" / self.version).is_dir():
            raise DataError(tables, "no lidarseg tables: download nuScenes-lidarseg and merge it into the base "
                                    f"dataset (its {self.version}/lidarseg.json and category.json into "
                                    f"{tables}, its lidarseg/{self.version}/ folder into {self.root / 'lidarseg'})")
        if "index" not in json.loads((tables / "category.json").read_text())[0]:
            raise DataError(tables / "category.json", "has no lidarseg 'index' fields: replace it with the "
                                                      "category.json of nuScenes-lidarseg")

    def scene_names(self) -> list[str]:
        """Names of all scenes, in table order."""
        return [s["name"] for s in self.nusc.scene]

    def _scene(self, name: str) -> dict:
        for s in self.nusc.scene:
            if s["name"] == name:
                return s
        raise DataError(self.root, f"no scene named {name!r}")

    def _to_world(self, sd: dict) -> np.ndarray:
        cs = self.nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
        ego = self.nusc.get("ego_pose", sd["ego_pose_token"])
        return self._pose(ego, "ego_pose") @ self._pose(cs, "calibrated_sensor")

    def _pose(self, record: dict, table: str) -> np.ndarray:
        """A record's (translation, rotation) as a matrix; a non-finite or zero quaternion blames the table row."""
        values = np.asarray([*record["translation"], *record["rotation"]], dtype=np.float64)
        if values.shape != (7,) or not np.isfinite(values).all() or not np.linalg.norm(values[3:]) > 0:
            raise DataError(self.root / self.version / f"{table}.json",
                            f"record {record['token']}: translation/rotation not 3 + 4 finite numbers "
                            "(with a non-zero quaternion)")
        return pose_to_matrix(record["translation"], record["rotation"])

    def _chain(self, scene_name: str, channel: str) -> list[dict]:
        first = self.nusc.get("sample", self._scene(scene_name)["first_sample_token"])
        if channel not in first["data"]:
            return []
        records, tok = [], first["data"][channel]
        while tok:
            sd = self.nusc.get("sample_data", tok)
            records.append(sd)
            tok = sd["next"]
        return records

    def _info(self, sd: dict) -> SweepInfo:
        return SweepInfo(token=sd["token"], path=self.root / sd["filename"], timestamp_us=int(sd["timestamp"]),
                         is_key_frame=bool(sd["is_key_frame"]), lidar_to_world=self._to_world(sd))

    def sweeps(self, scene_name: str) -> list[SweepInfo]:
        """Every LIDAR_TOP sample_data of a scene from its first sample, following ``next`` (key frames + sweeps)."""
        return [self._info(sd) for sd in self._chain(scene_name, LIDAR)]

    def key_frames(self, scene_name: str) -> list[SweepInfo]:
        """The LIDAR_TOP key frames of a scene (one per sample, 2 Hz): the ones with lidarseg ground truth."""
        out, tok = [], self._scene(scene_name)["first_sample_token"]
        while tok:
            sample = self.nusc.get("sample", tok)
            if LIDAR in sample["data"]:
                out.append(self._info(self.nusc.get("sample_data", sample["data"][LIDAR])))
            tok = sample["next"]
        return out

    def cameras(self, scene_name: str, channel: str = "CAM_FRONT") -> list[CameraInfo]:
        """Every sample_data of one camera channel of a scene (empty if the scene has no such camera)."""
        out = []
        for sd in self._chain(scene_name, channel):
            cs = self.nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
            mask = self.root / MASK_DIR / f"{sd['token']}.png"
            out.append(CameraInfo(token=sd["token"], path=self.root / sd["filename"],
                                  timestamp_us=int(sd["timestamp"]), is_key_frame=bool(sd["is_key_frame"]),
                                  camera_to_world=self._to_world(sd), intrinsic=self._intrinsic(cs),
                                  width=int(sd["width"]), height=int(sd["height"]),
                                  mask_path=mask if mask.exists() else None))
        return out

    def _intrinsic(self, cs: dict) -> np.ndarray:
        """A camera's 3x3 intrinsic matrix, checked (a broken one would project every point to NaN)."""
        k = np.asarray(cs["camera_intrinsic"], dtype=np.float64)
        if k.shape != (3, 3) or not np.isfinite(k).all():
            raise DataError(self.root / self.version / "calibrated_sensor.json",
                            f"record {cs['token']}: camera_intrinsic is not a finite 3x3 matrix")
        return k

    def points(self, sweep: SweepInfo) -> np.ndarray:
        """(N, 4) float32 x, y, z, intensity (raw 0..255) in the sweep's LiDAR frame; the ring is dropped."""
        path = sweep.path
        record_count(path, 20, "5 float32")
        points = np.fromfile(path, dtype=np.float32).reshape(-1, 5)[:, :4]
        check_finite(path, points[:, :3])
        check_finite(path, points[:, 3:], "intensity")
        return np.ascontiguousarray(points)

    def label_path(self, sweep: SweepInfo) -> Path | None:
        """The lidarseg file of a key frame (None for sweeps without labels)."""
        filename = self._label_files.get(sweep.token)
        return None if filename is None else self.root / filename

    def labels(self, sweep: SweepInfo) -> np.ndarray | None:
        """(N,) uint8 raw lidarseg ids of a key frame, or None for sweeps without labels."""
        path = self.label_path(sweep)
        if path is None:
            return None
        if not path.exists():
            raise DataError(path, "lidarseg label file not found")
        return read_lidarseg(path, record_count(sweep.path, 20, "5 float32"))


def camera_masks(root: str | Path, version: str, channel: str = "CAM_FRONT") -> list[tuple[Path, Path]]:
    """(camera image, ``pc2d_camera_masks/<token>.png``) pairs of every ``channel`` sample_data that has a mask."""
    from nuscenes.nuscenes import NuScenes

    root = Path(root)
    nusc = NuScenes(version=version, dataroot=str(root), verbose=False)
    pairs = [(root / sd["filename"], root / "pc2d_camera_masks" / f"{sd['token']}.png")
             for sd in nusc.sample_data if sd.get("channel") == channel]
    pairs = sorted(p for p in pairs if p[1].exists())
    if not pairs:
        raise DataError(root / "pc2d_camera_masks", f"no {channel} images with masks")
    return pairs
