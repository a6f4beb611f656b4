"""The synthetic world's nuScenes writer: small datasets in the layout of the official release with
nuScenes-lidarseg merged in, which the official devkit (and ``pc2d.datasets.nuscenes.NuScenesReader``) loads::

    <root>/<version>/{attribute,calibrated_sensor,category,ego_pose,instance,log,map,sample,
                      sample_annotation,sample_data,scene,sensor,visibility,lidarseg}.json
    <root>/samples/LIDAR_TOP/<log>__LIDAR_TOP__<timestamp_us>.pcd.bin    key frames, float32 x5
    <root>/sweeps/LIDAR_TOP/<log>__LIDAR_TOP__<timestamp_us>.pcd.bin     other sweeps
    <root>/samples|sweeps/<CAM_*>/<log>__<CAM_*>__<timestamp_us>.jpg    camera images (optional, any channels)
    <root>/lidarseg/<version>/<sample_data_token>_lidarseg.bin           uint8 raw lidarseg ids, key frames
    <root>/maps/<token>.png                                              a blank map mask per location
    <root>/pc2d_camera_masks/<camera sample_data token>.png              pc2d extension (not a nuScenes table):
                                                                         per-pixel raw lidarseg ids, uint8

Tokens are md5 hashes of names, so the same input writes byte-identical files. Non-key sweeps belong to the
next key frame's sample (the last sweeps after the final key frame to the last sample). Boxes are not written
(``instance`` and ``sample_annotation`` are empty tables).
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pc2d.datasets.nuscenes import LIDAR, MASK_DIR, TABLES
from pc2d.datasets.semantickitti import write_image_labels
from pc2d.io import write_bytes, write_text
from pc2d.taxonomy import get_raw_system


@dataclass
class NuCamera:
    """A camera rigidly mounted on the ego vehicle (OpenCV convention: x right, y down, z forward)."""

    camera_to_ego: np.ndarray  # (4, 4)
    intrinsic: np.ndarray  # (3, 3)
    width: int
    height: int
    channel: str = "CAM_FRONT"


@dataclass
class NuImage:
    """One camera's image taken with a sweep and, optionally, its pc2d mask."""

    rgb: np.ndarray  # (H, W, 3) uint8
    mask: np.ndarray | None = None  # (H, W) uint8 raw lidarseg ids


@dataclass
class NuSweep:
    """One LIDAR_TOP sweep, with optional lidarseg labels (key frames) and the camera images taken with it."""

    points: np.ndarray  # (N, 5) float32: x, y, z, intensity 0..255, ring
    ego_to_world: np.ndarray  # (4, 4)
    timestamp_us: int
    is_key_frame: bool
    labels: np.ndarray | None = None  # (N,) uint8 raw lidarseg ids (key frames)
    images: dict[str, NuImage] = field(default_factory=dict)  # camera channel -> image


@dataclass
class NuScene:
    """One scene: a LiDAR calibration, a list of sweeps in time order (the first a key frame), its cameras."""

    name: str
    location: str
    lidar_to_ego: np.ndarray  # (4, 4)
    sweeps: list[NuSweep] = field(default_factory=list)
    cameras: list[NuCamera] = field(default_factory=list)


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
    channels = [c.channel for c in scene.cameras]
    if len(set(channels)) != len(channels):
        raise ValueError(f"{scene.name}: camera channels must be distinct, got {channels}")
    for i, s in enumerate(scene.sweeps):
        if s.points.ndim != 2 or s.points.shape[1] != 5:
            raise ValueError(f"{scene.name} sweep {i}: points must be (N, 5), got {s.points.shape}")
        if s.labels is not None and (not s.is_key_frame or len(s.labels) != len(s.points)):
            raise ValueError(f"{scene.name} sweep {i}: labels need a key frame and one id per point")
        unknown = sorted(set(s.images) - set(channels))
        if unknown:
            raise ValueError(f"{scene.name} sweep {i}: images of {unknown} need those channels in scene.cameras")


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
        cam_cs = {cam.channel: self._calibrated(scene.name, cam.channel, "camera", cam.camera_to_ego,
                                                np.asarray(cam.intrinsic, dtype=np.float64).tolist())
                  for cam in scene.cameras}
        keys = [i for i, s in enumerate(scene.sweeps) if s.is_key_frame]
        samples = [token("sample", scene.name, i) for i in keys]
        for j, i in enumerate(keys):
            self.t["sample"].append({"token": samples[j], "timestamp": int(scene.sweeps[i].timestamp_us),
                                     "prev": samples[j - 1] if j else "",
                                     "next": samples[j + 1] if j + 1 < len(keys) else "",
                                     "scene_token": token("scene", scene.name)})
        # each sweep belongs to the next key frame's sample (the ones after the last key frame to the last one)
        owner = np.minimum(np.searchsorted(keys, np.arange(len(scene.sweeps))), len(keys) - 1)
        lidar_sd: list[dict] = []
        cam_sd: dict[str, list[dict]] = {channel: [] for channel in cam_cs}  # one linked chain per channel
        for i, sweep in enumerate(scene.sweeps):
            ego = token("ego_pose", scene.name, i)
            translation, rotation = matrix_to_pose(sweep.ego_to_world)
            self.t["ego_pose"].append({"token": ego, "translation": translation, "rotation": rotation,
                                       "timestamp": int(sweep.timestamp_us)})
            lidar_sd.append(self._lidar(scene, log, i, sweep, samples[owner[i]], ego, lidar_cs))
            for channel, image in sweep.images.items():
                cam_sd[channel].append(self._camera(scene.name, log, i, sweep, channel, image, samples[owner[i]],
                                                    ego, cam_cs[channel]))
        for records in (lidar_sd, *cam_sd.values()):
            _link(records)
            self.t["sample_data"].extend(records)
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

    def _camera(self, scene: str, log: str, i: int, sweep: NuSweep, channel: str, image: NuImage, sample: str,
                ego: str, cs: str) -> dict:
        sd = token("sample_data", scene, channel, i)
        folder = "samples" if sweep.is_key_frame else "sweeps"
        filename = f"{folder}/{channel}/{log}__{channel}__{int(sweep.timestamp_us)}.jpg"
        write_bytes(self.root / filename, _jpeg(image.rgb))
        if image.mask is not None:
            write_image_labels(self.root / MASK_DIR / f"{sd}.png", image.mask)
        height, width = image.rgb.shape[:2]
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
