"""nuScenes native format: a writer of small datasets the official devkit loads, and a reader through the devkit.

The writer produces the layout of the official release with nuScenes-lidarseg merged in::

    <root>/<version>/{attribute,calibrated_sensor,category,ego_pose,instance,log,map,sample,
                      sample_annotation,sample_data,scene,sensor,visibility,lidarseg}.json
    <root>/samples/LIDAR_TOP/<log>__LIDAR_TOP__<timestamp_us>.pcd.bin    key frames, float32 x5
    <root>/sweeps/LIDAR_TOP/<log>__LIDAR_TOP__<timestamp_us>.pcd.bin     other sweeps
    <root>/samples|sweeps/CAM_FRONT/<log>__CAM_FRONT__<timestamp_us>.jpg camera images (optional)
    <root>/lidarseg/<version>/<sample_data_token>_lidarseg.bin           uint8 raw lidarseg ids, key frames
    <root>/maps/<token>.png                                              a blank map mask per location
    <root>/pc2d_camera_masks/<camera sample_data_token>.png              pc2d extension (not a nuScenes table):
                                                                         per-pixel raw lidarseg ids, uint8

Tokens are md5 hashes of names, so the same input writes byte-identical files. Non-key sweeps belong to the
next key frame's sample (the last sweeps after the final key frame to the last sample). Boxes are not written
(``instance`` and ``sample_annotation`` are empty tables).

Predictions and pseudo-labels go in a parallel tree: ``<pred>/lidarseg/<split>/<sample_data_token>_lidarseg.bin``
(uint8 raw lidarseg ids), the layout of the devkit's lidarseg evaluation.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pc2d.datasets.semantickitti import check_finite, record_count, write_image_labels
from pc2d.errors import DataError
from pc2d.io import write_bytes, write_text
from pc2d.taxonomy import get_raw_system

LIDAR = "LIDAR_TOP"
TABLES = ("attribute", "calibrated_sensor", "category", "ego_pose", "instance", "log", "map", "sample",
          "sample_annotation", "sample_data", "scene", "sensor", "visibility")
MASK_DIR = "pc2d_camera_masks"


@dataclass
class NuCamera:
    """A camera rigidly mounted on the ego vehicle (OpenCV convention: x right, y down, z forward)."""

    camera_to_ego: np.ndarray  # (4, 4)
    intrinsic: np.ndarray  # (3, 3)
    width: int
    height: int
    channel: str = "CAM_FRONT"


@dataclass
class NuSweep:
    """One LIDAR_TOP sweep, with optional lidarseg labels (key frames) and a camera image taken with it."""

    points: np.ndarray  # (N, 5) float32: x, y, z, intensity 0..255, ring
    ego_to_world: np.ndarray  # (4, 4)
    timestamp_us: int
    is_key_frame: bool
    labels: np.ndarray | None = None  # (N,) uint8 raw lidarseg ids (key frames)
    image: np.ndarray | None = None  # (H, W, 3) uint8
    image_mask: np.ndarray | None = None  # (H, W) uint8 raw lidarseg ids


@dataclass
class NuScene:
    """One scene: a LiDAR calibration, a list of sweeps in time order (the first a key frame), a camera."""

    name: str
    location: str
    lidar_to_ego: np.ndarray  # (4, 4)
    sweeps: list[NuSweep] = field(default_factory=list)
    camera: NuCamera | None = None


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


def token(*parts: object) -> str:
    """A deterministic 32-hex-digit token (the nuScenes token shape) from a name."""
    return hashlib.md5("/".join(str(p) for p in parts).encode()).hexdigest()


def matrix_to_pose(m: np.ndarray) -> tuple[list[float], list[float]]:
    """(4, 4) rigid transform -> (translation [x,y,z], rotation quaternion [w,x,y,z] with w >= 0)."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(m, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    q = np.array([w, x, y, z])
    q = -q if w < 0 else q
    return m[:3, 3].tolist(), q.tolist()


def pose_to_matrix(translation: list[float], rotation: list[float]) -> np.ndarray:
    """(translation, quaternion [w,x,y,z]) -> (4, 4) float64 (what the devkit's Quaternion does)."""
    from pyquaternion import Quaternion

    m = np.eye(4)
    m[:3, :3] = Quaternion(rotation).rotation_matrix
    m[:3, 3] = translation
    return m


def _category_table() -> list[dict]:
    names = get_raw_system("nuscenes").names
    return [{"token": token("category", n), "name": n, "description": f"lidarseg class {i}", "index": i}
            for i, n in names.items()]


def _jpeg(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="JPEG", quality=92)
    return buf.getvalue()


def _png(mask: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(mask, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _check_scene(scene: NuScene) -> None:
    if not scene.sweeps or not scene.sweeps[0].is_key_frame:
        raise ValueError(f"{scene.name}: the first sweep must be a key frame (the devkit starts there)")
    times = np.array([s.timestamp_us for s in scene.sweeps])
    if (np.diff(times) <= 0).any():
        raise ValueError(f"{scene.name}: sweep timestamps must increase")
    for i, s in enumerate(scene.sweeps):
        if s.points.ndim != 2 or s.points.shape[1] != 5:
            raise ValueError(f"{scene.name} sweep {i}: points must be (N, 5), got {s.points.shape}")
        if s.labels is not None and (not s.is_key_frame or len(s.labels) != len(s.points)):
            raise ValueError(f"{scene.name} sweep {i}: labels need a key frame and one id per point")
        if s.image is not None and scene.camera is None:
            raise ValueError(f"{scene.name} sweep {i}: an image needs scene.camera")


class _Writer:
    """Accumulates the tables of a dataset while writing its data files."""

    def __init__(self, root: Path, version: str):
        self.root, self.version = root, version
        self.t: dict[str, list[dict]] = {name: [] for name in (*TABLES, "lidarseg")}
        self.t["category"] = _category_table()
        self.sensors: set[str] = set()

    def sensor(self, channel: str, modality: str) -> str:
        tok = token("sensor", channel)
        if channel not in self.sensors:
            self.sensors.add(channel)
            self.t["sensor"].append({"token": tok, "channel": channel, "modality": modality})
        return tok

    def scene(self, scene: NuScene) -> None:
        _check_scene(scene)
        log = f"pc2d-{scene.name}"
        self.t["log"].append({"token": token("log", scene.name), "logfile": log, "vehicle": "pc2d",
                              "date_captured": "2026-01-01", "location": scene.location})
        lidar_cs = self._calibrated(scene.name, LIDAR, "lidar", scene.lidar_to_ego, [])
        cam_cs = None
        if scene.camera is not None:
            cam = scene.camera
            cam_cs = self._calibrated(scene.name, cam.channel, "camera", cam.camera_to_ego,
                                      np.asarray(cam.intrinsic, dtype=np.float64).tolist())
        keys = [i for i, s in enumerate(scene.sweeps) if s.is_key_frame]
        samples = [token("sample", scene.name, i) for i in keys]
        for j, i in enumerate(keys):
            self.t["sample"].append({"token": samples[j], "timestamp": int(scene.sweeps[i].timestamp_us),
                                     "prev": samples[j - 1] if j else "",
                                     "next": samples[j + 1] if j + 1 < len(keys) else "",
                                     "scene_token": token("scene", scene.name)})
        # each sweep belongs to the next key frame's sample (the ones after the last key frame to the last one)
        owner = np.minimum(np.searchsorted(keys, np.arange(len(scene.sweeps))), len(keys) - 1)
        lidar_sd, cam_sd = [], []
        for i, sweep in enumerate(scene.sweeps):
            ego = token("ego_pose", scene.name, i)
            translation, rotation = matrix_to_pose(sweep.ego_to_world)
            self.t["ego_pose"].append({"token": ego, "translation": translation, "rotation": rotation,
                                       "timestamp": int(sweep.timestamp_us)})
            lidar_sd.append(self._lidar(scene, log, i, sweep, samples[owner[i]], ego, lidar_cs))
            if sweep.image is not None:
                cam_sd.append(self._camera(scene, log, i, sweep, samples[owner[i]], ego, cam_cs))
        _link(lidar_sd)
        _link(cam_sd)
        self.t["sample_data"].extend(lidar_sd + cam_sd)
        self.t["scene"].append({"token": token("scene", scene.name), "log_token": token("log", scene.name),
                                "nbr_samples": len(samples), "first_sample_token": samples[0],
                                "last_sample_token": samples[-1], "name": scene.name,
                                "description": "pc2d synthetic scene"})

    def _calibrated(self, scene: str, channel: str, modality: str, to_ego: np.ndarray, intrinsic: list) -> str:
        tok = token("calibrated_sensor", scene, channel)
        translation, rotation = matrix_to_pose(to_ego)
        self.t["calibrated_sensor"].append({"token": tok, "sensor_token": self.sensor(channel, modality),
                                            "translation": translation, "rotation": rotation,
                                            "camera_intrinsic": intrinsic})
        return tok

    def _lidar(self, scene: NuScene, log: str, i: int, sweep: NuSweep, sample: str, ego: str, cs: str) -> dict:
        sd = token("sample_data", scene.name, LIDAR, i)
        folder = "samples" if sweep.is_key_frame else "sweeps"
        filename = f"{folder}/{LIDAR}/{log}__{LIDAR}__{int(sweep.timestamp_us)}.pcd.bin"
        write_bytes(self.root / filename, np.ascontiguousarray(sweep.points, dtype=np.float32).tobytes())
        if sweep.labels is not None:
            label_file = f"lidarseg/{self.version}/{sd}_lidarseg.bin"
            write_bytes(self.root / label_file, np.asarray(sweep.labels, dtype=np.uint8).tobytes())
            self.t["lidarseg"].append({"token": sd, "sample_data_token": sd,  # the devkit: get("lidarseg", sd)
                                       "filename": label_file})
        return {"token": sd, "sample_token": sample, "ego_pose_token": ego, "calibrated_sensor_token": cs,
                "timestamp": int(sweep.timestamp_us), "fileformat": "pcd", "is_key_frame": bool(sweep.is_key_frame),
                "height": 0, "width": 0, "filename": filename, "prev": "", "next": ""}

    def _camera(self, scene: NuScene, log: str, i: int, sweep: NuSweep, sample: str, ego: str, cs: str) -> dict:
        cam = scene.camera
        sd = token("sample_data", scene.name, cam.channel, i)
        folder = "samples" if sweep.is_key_frame else "sweeps"
        filename = f"{folder}/{cam.channel}/{log}__{cam.channel}__{int(sweep.timestamp_us)}.jpg"
        write_bytes(self.root / filename, _jpeg(sweep.image))
        if sweep.image_mask is not None:
            write_image_labels(self.root / MASK_DIR / f"{sd}.png", sweep.image_mask)
        height, width = sweep.image.shape[:2]
        return {"token": sd, "sample_token": sample, "ego_pose_token": ego, "calibrated_sensor_token": cs,
                "timestamp": int(sweep.timestamp_us), "fileformat": "jpg", "is_key_frame": bool(sweep.is_key_frame),
                "height": int(height), "width": int(width), "filename": filename, "prev": "", "next": ""}

    def finish(self) -> None:
        by_location: dict[str, list[str]] = {}
        for log in self.t["log"]:
            by_location.setdefault(log["location"], []).append(log["token"])
        for location, logs in sorted(by_location.items()):
            tok = token("map", location)
            filename = f"maps/{tok}.png"
            write_bytes(self.root / filename, _png(np.zeros((8, 8), dtype=np.uint8)))
            self.t["map"].append({"token": tok, "log_tokens": logs, "category": "semantic_prior",
                                  "filename": filename})
        (self.root / "lidarseg" / self.version).mkdir(parents=True, exist_ok=True)
        for name, rows in self.t.items():
            write_text(self.root / self.version / f"{name}.json", json.dumps(rows, indent=0) + "\n")


def _link(records: list[dict]) -> None:
    for a, b in zip(records, records[1:]):
        a["next"], b["prev"] = b["token"], a["token"]


def write_nuscenes(root: str | Path, scenes: list[NuScene], version: str = "v1.0-mini") -> None:
    """Write ``scenes`` as a nuScenes dataset (with lidarseg merged in) that ``NuScenes(version, root)`` loads."""
    writer = _Writer(Path(root), version)
    for scene in scenes:
        writer.scene(scene)
    writer.finish()


def write_lidarseg(pred_root: str | Path, sample_data_token: str, labels: np.ndarray, split: str = "test") -> Path:
    """Write one sweep's predicted (or pseudo-) labels as uint8 raw lidarseg ids; returns the file written."""
    labels = np.asarray(labels)
    if labels.size and (labels.min() < 0 or labels.max() > 255):
        raise ValueError("lidarseg ids must lie in 0..255")
    path = lidarseg_path(pred_root, sample_data_token, split)
    write_bytes(path, labels.astype(np.uint8).tobytes())
    return path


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
        labels = np.fromfile(path, dtype=np.uint8)
        num_points = record_count(sweep.path, 20, "5 float32")
        if labels.size != num_points:
            raise DataError(path, f"has {labels.size} labels but the sweep has {num_points} points")
        return labels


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
