"""Drive the ego through one procedural world per sequence, scan it, photograph it, write the native format.

``simulate(cfg, out)`` writes a SemanticKITTI, nuScenes or SynLiDAR dataset root. Each sequence (scene) is its
own street, generated from ``(seed, sequence name)`` alone (sequence "08" is the same street whether it is
simulated alone or beside "00"), so the same config writes byte-identical files and
a re-run skips the sequences already written (SemanticKITTI/SynLiDAR: one atomic folder per sequence; nuScenes:
the whole table set, complete once ``lidarseg.json`` exists).

Frames: the vehicle frame is on the ground under the ego, x forward, z up. SemanticKITTI/SynLiDAR LiDARs are
x forward, y left; the nuScenes LIDAR_TOP is x right, y forward (``lidar_to_ego`` turns it by -90 deg about z).
Cameras use the OpenCV convention (x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pc2d.io import atomic_path, write_json
from pc2d.sim.classes import raw_ids
from pc2d.sim.config import SimConfig
from pc2d.sim.histogram import SequenceCounts, counts_path, write_histogram
from pc2d.sim.sensors import CameraImage, Caster, LidarScan, beam_directions, lidar_scan, render_camera
from pc2d.sim.world import World, build_world

# OpenCV camera axes in a frame with x forward, y left, z up (columns: camera x, y, z)
_CAM_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
# nuScenes LIDAR_TOP axes in the ego frame (columns: lidar x = right, y = forward, z = up)
_NUSCENES_LIDAR_AXES = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
KITTI_STEREO_BASELINE = 0.54  # P1/P3 right cameras (m)
KITTI_CAM2_OFFSET = 0.06  # P2 left colour camera offset from camera 0 (m)
KITTI_CAMERA = "image_2"  # the colour camera the SemanticKITTI-like world renders
NUSCENES_EPOCH_US = 1_533_000_000_000_000


@dataclass
class Frame:
    """One scan of a sequence with the poses it was taken from."""

    index: int
    time: float  # s since the start of the sequence
    vehicle: np.ndarray  # (4, 4) world <- vehicle
    lidar: np.ndarray  # (4, 4) world <- LiDAR sensor
    scan: LidarScan
    images: dict[str, CameraImage]  # camera name (KITTI_CAMERA or a nuScenes channel) -> image; empty: none taken


def _rigid(R: np.ndarray, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def lidar_mount(cfg: SimConfig) -> np.ndarray:
    """vehicle <- LiDAR for the format's sensor frame convention."""
    axes = _NUSCENES_LIDAR_AXES if cfg.format == "nuscenes" else np.eye(3)
    return _rigid(axes, (cfg.lidar.mount_forward, 0.0, cfg.lidar.mount_height))


def velo_to_cam(cfg: SimConfig) -> np.ndarray:
    """KITTI ``Tr``: camera 0 <- LiDAR, with camera 0 ``camera.mount_forward`` ahead of the LiDAR."""
    centre = (cfg.camera.mount_forward, 0.0, cfg.camera.mount_height - cfg.lidar.mount_height)
    return np.linalg.inv(_rigid(_CAM_AXES, centre))


def intrinsics(cfg: SimConfig, focal_scale: float = 1.0) -> tuple[np.ndarray, int, int]:
    """Camera matrix and image size after ``camera.scale`` (principal point at the image centre); ``focal_scale``:
    a wider (< 1) lens than ``camera.focal`` on the same sensor."""
    c = cfg.camera
    w, h = max(int(round(c.width * c.scale)), 8), max(int(round(c.height * c.scale)), 8)
    f = c.focal * c.scale * focal_scale
    return np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]]), w, h


def kitti_calib(cfg: SimConfig) -> dict[str, np.ndarray]:
    """P0..P3 (rectified, camera 0 frame) and Tr, as in KITTI's calib.txt."""
    K, _, _ = intrinsics(cfg)
    fx = K[0, 0]
    P = {}
    for name, tx in (("P0", 0.0), ("P1", -KITTI_STEREO_BASELINE), ("P2", KITTI_CAM2_OFFSET),
                     ("P3", KITTI_CAM2_OFFSET - KITTI_STEREO_BASELINE)):
        P[name] = np.hstack([K, [[fx * tx], [0.0], [0.0]]])
    P["Tr"] = velo_to_cam(cfg)[:3]
    return P


def camera_rig(cfg: SimConfig) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Camera name -> (vehicle <- camera (OpenCV axes), camera matrix): KITTI image_2 through Tr and P2; each
    nuScenes ``camera.channels`` directly, turned by its yaw about the vehicle's up axis (``CAMERAS``)."""
    if cfg.format != "nuscenes":
        cam2_from_cam0 = _rigid(np.eye(3), (KITTI_CAM2_OFFSET, 0.0, 0.0))
        return {KITTI_CAMERA: (lidar_mount(cfg) @ np.linalg.inv(cam2_from_cam0 @ velo_to_cam(cfg)),
                               intrinsics(cfg)[0])}
    from scipy.spatial.transform import Rotation

    from pc2d.datasets.nuscenes import CAMERAS

    centre = (cfg.camera.mount_forward, 0.0, cfg.camera.mount_height)
    rig = {}
    for channel in cfg.camera.channels:
        mount = CAMERAS[channel]
        yaw = Rotation.from_euler("z", mount.yaw_deg, degrees=True).as_matrix()
        rig[channel] = (_rigid(yaw @ _CAM_AXES, centre), intrinsics(cfg, mount.focal_scale)[0])
    return rig


def _seed(cfg: SimConfig, name: str, *more: int) -> list[int]:
    """Random seed of sequence ``name``: its own world whatever the other sequences of the run are."""
    return [cfg.seed, *name.encode(), *more]


def sequence_world(cfg: SimConfig, name: str) -> World:
    """The world of sequence ``name``: a function of (seed, name), the style and the duration only."""
    duration = cfg.num_scans / cfg.lidar.rate_hz
    return build_world(cfg.style, np.random.default_rng(_seed(cfg, name)), duration,
                       margin=min(cfg.lidar.max_range, 90.0))


def frames(cfg: SimConfig, name: str, world: World | None = None) -> Iterator[Frame]:
    """The scans (and camera images) of sequence ``name``, one after the other."""
    world = world or sequence_world(cfg, name)
    caster = Caster(world.static)
    mount, rig = lidar_mount(cfg), camera_rig(cfg)
    _, w, h = intrinsics(cfg)
    beams = beam_directions(cfg.lidar)
    for i in range(cfg.num_scans):
        t = i / cfg.lidar.rate_hz
        vehicle = world.ego_pose(t)
        lidar = vehicle @ mount
        rng = np.random.default_rng(_seed(cfg, name, 1_000_000 + i))
        dynamic = world.dynamic(t, lidar[:3, 3], cfg.lidar.max_range + 20)
        scan = lidar_scan(caster, dynamic, lidar, cfg.lidar, rng, beams)
        images = {}
        if cfg.camera.enabled and i % max(cfg.camera.every, 1) == 0:
            images = {name: render_camera(caster, dynamic, K, np.linalg.inv(vehicle @ cam_mount), w, h, rng,
                                          cfg.camera.noise, world.sun, cfg.camera.appearance, cfg.camera.scale)
                      for name, (cam_mount, K) in rig.items()}
        yield Frame(i, t, vehicle, lidar, scan, images)


# names used to extend a config's sequence list: the real datasets' own (nuScenes: v1.0-mini, then trainval)
_MORE_NAMES = {
    "semantickitti": [f"{i:02d}" for i in range(22)],
    "synlidar": [f"{i:02d}" for i in range(13)],
    "nuscenes": ["scene-0061", "scene-0553", "scene-0655", "scene-0757", "scene-0796", "scene-1077", "scene-1094",
                 "scene-1100", "scene-0103", "scene-0916"] + [f"scene-{i:04d}" for i in range(1, 1200)],
}


def sequence_names(cfg: SimConfig, count: int) -> list[str]:
    """The first ``count`` sequence names: the config's, then the format's usual names not yet taken."""
    names = list(cfg.sequences)
    names += [n for n in _MORE_NAMES[cfg.format] if n not in names]
    return names[:count]


def simulate(cfg: SimConfig, out: str | Path, progress: bool = True, force: bool = False) -> Path:
    """Write the dataset of ``cfg`` under ``out`` (skipping sequences already written); returns ``out``.

    A root simulated with another config is refused (``force``: replaced), see ``pc2d.sim.rerun``.
    """
    from pc2d.rerun import output_lock
    from pc2d.sim.rerun import claim_root

    out = Path(out)
    write = {"semantickitti": _write_kitti_like, "synlidar": _write_kitti_like, "nuscenes": _write_nuscenes}
    with output_lock(out):
        claim_root(cfg, out, force)
        write[cfg.format](cfg, out, progress)
        write_histogram(out, cfg.format, cfg.sequences)
    return out


def _bar(total: int, desc: str, progress: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="scan", disable=not progress, leave=False)


def _write_kitti_like(cfg: SimConfig, out: Path, progress: bool) -> None:
    """SemanticKITTI (camera-frame poses, calib.txt, image_2 + image_2_labels) or SynLiDAR (LiDAR poses)."""
    from pc2d.datasets import semantickitti as sk

    kitti = cfg.format == "semantickitti"
    calib = kitti_calib(cfg) if kitti else None
    for name in cfg.sequences:
        final = out / "sequences" / name
        if final.exists():
            continue
        with atomic_path(final) as seq, _bar(cfg.num_scans, f"sequence {name}", progress) as bar:
            poses, counts = [], SequenceCounts()
            for f in frames(cfg, name):
                stem = f"{f.index:06d}"
                labels = raw_ids(cfg.format, f.scan.cls, f.scan.moving)
                counts.add(labels, f.scan.instance)
                sk.write_points(seq / "velodyne" / f"{stem}.bin", np.column_stack([f.scan.points, f.scan.intensity]))
                sk.write_labels(seq / "labels" / f"{stem}.label", labels, f.scan.instance)
                if f.images:
                    image = f.images[KITTI_CAMERA]
                    _write_png(seq / "image_2" / f"{stem}.png", image.rgb)
                    sk.write_image_labels(seq / "image_2_labels" / f"{stem}.png",
                                          raw_ids(cfg.format, image.cls, image.moving))
                poses.append(f.lidar)
                bar.update()
            poses = np.linalg.inv(poses[0]) @ np.stack(poses)
            if kitti:
                sk.write_calib(seq / "calib.txt", calib)
                poses = sk.lidar_to_camera_poses(poses, velo_to_cam(cfg))
            sk.write_poses(seq / "poses.txt", poses)
            sk.write_times(seq / "times.txt", np.arange(cfg.num_scans) / cfg.lidar.rate_hz)
            write_json(counts_path(out, name), counts.to_json())


def _write_png(path: Path, rgb: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(rgb).save(tmp, format="PNG", compress_level=1)  # fast; the files stay deterministic


def _write_nuscenes(cfg: SimConfig, out: Path, progress: bool) -> None:
    """All scenes as one nuScenes v1.0-mini table set; scenes are generated one at a time while writing."""
    from pc2d.sim.nuscenes_writer import write_nuscenes

    if (out / "v1.0-mini" / "lidarseg.json").exists():
        return
    write_nuscenes(out, _nuscenes_scenes(cfg, out, progress), version="v1.0-mini")


def _nuscenes_scenes(cfg: SimConfig, out: Path, progress: bool):
    from pc2d.sim.nuscenes_writer import NuCamera, NuImage, NuScene, NuSweep

    _, w, h = intrinsics(cfg)
    cameras = [NuCamera(camera_to_ego=mount, intrinsic=K, width=w, height=h, channel=channel)
               for channel, (mount, K) in camera_rig(cfg).items()] if cfg.camera.enabled else []
    for index, name in enumerate(cfg.sequences):
        base = NUSCENES_EPOCH_US + index * 100_000_000
        sweeps, counts = [], SequenceCounts()
        with _bar(cfg.num_scans, name, progress) as bar:
            for f in frames(cfg, name):
                key = f.index % cfg.keyframe_every == 0
                points = np.column_stack([f.scan.points, f.scan.intensity, f.scan.ring]).astype(np.float32)
                labels = raw_ids("nuscenes", f.scan.cls).astype(np.uint8) if key else None
                if key:
                    counts.add(labels.astype(np.int64), f.scan.instance)
                images = {channel: NuImage(image.rgb, raw_ids("nuscenes", image.cls).astype(np.uint8))
                          for channel, image in f.images.items()}
                sweeps.append(NuSweep(points=points, ego_to_world=f.vehicle,
                                      timestamp_us=base + int(round(f.time * 1e6)), is_key_frame=key, labels=labels,
                                      images=images))
                bar.update()
        write_json(counts_path(out, name), counts.to_json())
        yield NuScene(name=name, location=cfg.location, lidar_to_ego=lidar_mount(cfg), sweeps=sweeps, cameras=cameras)
