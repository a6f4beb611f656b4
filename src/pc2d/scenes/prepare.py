"""Build prepared scenes from native datasets: crop, register, equalise, label, normals, colour; write atomically.

The recipe follows the authors' release (docs/paper-fidelity.md, "Data and scenes") where it speaks:

- SemanticKITTI / SynLiDAR: scenes of ``scans_per_scene`` consecutive scans, ``<seq>_<start:06d>_<end:06d>``;
  a last partial chunk of fewer than N/2 scans is merged into the previous scene (so no scan is dropped);
  optional extension scans (every f-th of E before and after); the first scan of the frame list (the first
  extension scan when extension is on) defines the scene frame; poses ``inv(T_ref) @ T_i``.
- Crop per scan in its own sensor frame (near cube, far box; dataset defaults in ``config.CROP_DEFAULTS``).
- Intensity: histogram equalisation per scan (over the points the crop keeps), then once more over the scene
  (SemanticKITTI / SynLiDAR); per sweep only for nuScenes.
- Scan folders (``pc2d.datasets.folder``): the SemanticKITTI recipe on the folder's one sequence, without a
  crop by default; poses from ``poses.txt`` or, when it is missing, KISS-ICP (written there first); the
  sensor height above the ground plane in ``meta["sensor_height"]`` (the virtual cameras' reference).
- nuScenes: one scene per nuScenes scene, all LIDAR_TOP sweeps; key-frame ground truth (``label_source`` 1)
  reaches every other sweep point by a K=5 nearest-neighbour majority vote in the scene frame (ties: the
  nearest neighbour's label; ``label_source`` 2).
- Normals: Open3D on one point per ``normals_voxel`` voxel, broadcast to the voxel's points, then each point's
  normal is flipped toward its own sensor origin.
- Colour (optional): SemanticKITTI image_2 of frames start-80..end+80 through P2 and Tr; nuScenes from the
  ``colour_cameras`` in priority order (the six, CAM_FRONT first: a point keeps the first camera's colour that
  sees it); z-buffer depth test with margin 0.5 m, within a camera a later image overwrites an earlier colour;
  unseen points are grey.

Everything of a scene is read and computed before anything is written, and ``write_scene`` is atomic, so a bad
input raises one ``DataError`` and leaves no half-written scene folder; a re-run skips complete scenes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.config import to_dict
from pc2d.errors import ConfigError, DataError, warn
from pc2d.scenes.chunks import SceneSpan, sequence_scenes
from pc2d.scenes.config import SENSOR_HEIGHTS, PrepareConfig
from pc2d.scenes.geometry import crop_mask, relative_poses, transform
from pc2d.scenes.intensity import equalise_scans
from pc2d.scenes.normals import scene_normals
from pc2d.scenes.propagate import ANNOTATED, NONE, propagate_labels
from pc2d.scenes.scene import is_complete, write_scene

# A scan loader: index in the scene's frame list -> ((N, 4) float32 x, y, z, remission, raw labels or None).
ScanLoader = Callable[[int], tuple[np.ndarray, "np.ndarray | None"]]


class EmptySceneError(DataError):
    """No point of a scene survives the crop (or its scans are empty): the scene is skipped, never written."""


@dataclass
class Job:
    """One scene to prepare: its name and how to build it."""

    name: str
    build: Callable[[], tuple[dict[str, np.ndarray], dict[str, Any]]]


def assemble(load: ScanLoader, poses: np.ndarray, cfg: PrepareConfig, scene_pass: bool,
             remission_scale: float, paths: Callable[[int], str]) -> dict[str, np.ndarray]:
    """Crop each scan in its sensor frame, register it with ``poses`` (scan -> scene), equalise, stack.

    Remissions are divided by ``remission_scale`` (nuScenes: 255, as the authors do) and equalised over the
    points the crop keeps. ``paths(i)`` names scan i's label file for errors. Returns the per-point arrays of
    ``scene.py``.
    """
    from pc2d.taxonomy import get_raw_system

    raw = get_raw_system(cfg.dataset)
    unlabelled = raw.unlabelled_id
    radius, box = cfg.crop()
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("points", "rem", "labels", "source", "point_index")}
    sizes = np.zeros(len(poses), np.int64)
    for i in range(len(poses)):
        pts, lab = load(i)
        if lab is not None and len(lab) != len(pts):
            raise DataError(paths(i), f"has {len(lab)} labels for a scan of {len(pts)} points")
        if lab is not None:
            check_label_ids(paths(i), lab, raw.ids, cfg.dataset)
        sizes[i] = len(pts)
        keep = np.flatnonzero(crop_mask(pts, radius, box)).astype(np.int32)
        cols["points"].append(transform(pts[keep], poses[i]))
        cols["rem"].append(pts[keep, 3] / np.float32(remission_scale))
        cols["labels"].append(np.full(len(keep), unlabelled, np.int32) if lab is None
                              else np.asarray(lab)[keep].astype(np.int32))
        cols["source"].append(np.full(len(keep), NONE if lab is None else ANNOTATED, np.uint8))
        cols["point_index"].append(keep)
    if cfg.equalise:
        intensity = equalise_scans(cols["rem"], scene_pass)
    else:
        intensity = [np.clip(r, 0, 1) for r in cols["rem"]]
    counts = [len(k) for k in cols["point_index"]]
    if not sum(counts):
        raise EmptySceneError(None, f"no point of its {len(poses)} scan(s) is left after the crop "
                                    f"({int(sizes.sum())} before it; radius_close={radius}, box_far={box})")
    return {
        "points": np.concatenate(cols["points"]),
        "intensity": np.concatenate(intensity),
        "labels": np.concatenate(cols["labels"]),
        "label_source": np.concatenate(cols["source"]),
        "scan_index": np.repeat(np.arange(len(poses), dtype=np.int32), counts),
        "point_index": np.concatenate(cols["point_index"]),
        "scan_sizes": sizes,
        "poses": poses,
    }


def check_label_ids(path: str, labels: np.ndarray, known: np.ndarray, dataset: str) -> None:
    """Refuse raw ids the dataset's class system does not know now, rather than at ``pc2d generate``."""
    ids = np.unique(np.asarray(labels))
    unknown = ids[~np.isin(ids, known)]
    if unknown.size:
        shown = ", ".join(str(int(i)) for i in unknown[:8]) + (", ..." if unknown.size > 8 else "")
        raise DataError(path, f"label ids unknown to the {dataset} class system: {shown} "
                              "(see `pc2d taxonomy show` for the known ids)")


def add_normals(arrays: dict[str, np.ndarray], cfg: PrepareConfig) -> None:
    """Normals oriented toward each point's sensor origin ``poses[scan_index, :3, 3]``."""
    origins = arrays["poses"][:, :3, 3].astype(np.float32)[arrays["scan_index"]]
    arrays["normals"] = scene_normals(arrays["points"], origins, cfg.normals_knn, cfg.normals_radius,
                                      cfg.normals_voxel)


def settings_meta(cfg: PrepareConfig) -> dict[str, Any]:
    """The settings every scene records in meta.json."""
    radius, box = cfg.crop()
    return {
        "source_root": str(Path(cfg.root).resolve()),
        "crop": {"radius_close": radius, "box_far": box, "frame": "sensor"},
        "equalisation": {"enabled": cfg.equalise, "method": "histogram-256", "range": [0, 245 / 255],
                         "passes": "per-scan" if cfg.dataset == "nuscenes" else "per-scan+scene"},
        "normals": {"enabled": cfg.normals, "knn": cfg.normals_knn, "radius": cfg.normals_radius,
                    "voxel": cfg.normals_voxel, "oriented": "toward sensor origin"},
        "config": to_dict(cfg),
    }


def finish(arrays: dict[str, np.ndarray], meta: dict[str, Any], cfg: PrepareConfig) -> dict[str, Any]:
    """Normals, counts and the nominal sensor height, shared by every dataset."""
    if cfg.record_sensor_height and cfg.dataset in SENSOR_HEIGHTS:
        meta.setdefault("sensor_height", SENSOR_HEIGHTS[cfg.dataset])
    if cfg.normals:
        add_normals(arrays, cfg)
    src = np.bincount(arrays["label_source"], minlength=3)
    meta["counts"] = {"points": int(len(arrays["points"])), "original_points": int(arrays["scan_sizes"].sum()),
                      "scans": int(len(arrays["poses"])), "annotated": int(src[1]), "propagated": int(src[2]),
                      "unlabelled": int(src[0])}
    return meta


# ---------------------------------------------------------------- SemanticKITTI / SynLiDAR / scan folders


def open_sequence(cfg: PrepareConfig, seq: str) -> Any:
    """The foundation's reader of one sequence, with the checks a scene needs (pose count, no missing scan)."""
    if cfg.dataset == "folder":
        return open_folder(cfg, seq)
    from pc2d.datasets import sequence_module
    from pc2d.datasets.semantickitti import read_poses

    s = sequence_module(cfg.dataset).Sequence(cfg.root, seq)
    for i, f in enumerate(s.frames):
        if int(f) != i:
            raise DataError(s.dir / "velodyne" / f"{i:06d}.bin",
                            "missing from the sequence (scans must be consecutive)")
    num_poses = len(read_poses(s.dir / "poses.txt"))
    if num_poses != s.num_scans:
        raise DataError(s.dir / "poses.txt", f"has {num_poses} poses for {s.num_scans} scans")
    _ = s.lidar_poses  # parse (and check) poses and calib before any scene is built
    check_file_sizes(s)
    return s


def open_folder(cfg: PrepareConfig, seq: str) -> Any:
    """A scan folder; its poses are estimated with KISS-ICP first (and written beside the scans) when missing."""
    from pc2d.datasets.folder import Sequence
    from pc2d.datasets.odometry import ensure_poses

    s = Sequence(cfg.root, seq, cfg.intensity_range)
    ensure_poses(s, cfg.poses_max_range)
    _ = s.lidar_poses  # parse and check (one pose per scan) before any scene is built
    return s


def folder_sensor_height(seq: Any, frames: list[int]) -> float | None:
    """The sensor's height above the ground plane under the trajectory, from up to 10 of the scene's scans."""
    from pc2d.scenes.ground import trajectory_sensor_height

    picks = np.unique(np.linspace(0, len(frames) - 1, min(10, len(frames))).astype(int))
    scans = [seq.points(frames[i])[:, :3] for i in picks]
    height = trajectory_sensor_height(scans)
    shown = "no ground found, the views keep their default" if height is None else f"{height:.2f} m"
    print(f"{seq.seq}: sensor height above the ground plane {shown} (scans {frames[0]}-{frames[-1]})",
          file=sys.stderr)
    return height


def check_file_sizes(seq: Any) -> None:
    """Every scan's ``.bin`` and ``.label`` sizes agree, checked from the sizes alone before any scene is
    written (a content error, NaN or an unknown id, is found when its scene is built)."""
    from pc2d.datasets.semantickitti import read_labels

    labelled = seq.has_labels
    for i in range(seq.num_scans):
        n, path = seq.num_points(i), seq.label_path(i)
        if not labelled:
            continue
        if not path.exists():
            raise DataError(path, "missing (the sequence has labels for other scans)")
        if path.stat().st_size != 4 * n:
            read_labels(path, n)  # raises the precise message: not a multiple of 4, or the count


def kitti_scene(cfg: PrepareConfig, seq: Any, span: SceneSpan) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One SemanticKITTI/SynLiDAR/scan-folder scene: frames of ``span`` registered into its first frame."""
    frames = list(span.frames)
    poses = relative_poses(seq.lidar_poses[frames])

    def load(i: int) -> tuple[np.ndarray, np.ndarray | None]:  # label files: checked by check_file_sizes
        return seq.points(frames[i]), seq.labels(frames[i])

    arrays = assemble(load, poses, cfg, scene_pass=True, remission_scale=1.0,
                      paths=lambda i: str(seq.label_path(frames[i])))
    meta: dict[str, Any] = {
        "dataset": cfg.dataset, "name": span.name, "sequence": span.sequence,
        "scans": [seq.frames[f] for f in frames], "frames": [span.start, span.end],
        "extension": list(span.extension), **settings_meta(cfg),
    }
    if cfg.dataset == "folder":
        meta["intensity_range"] = seq.intensity_range
        meta["sensor_height"] = folder_sensor_height(seq, frames)
    if cfg.dataset == "semantickitti":
        meta["calib"] = {k: np.asarray(seq.calib[k]).tolist() for k in ("Tr", "P2") if k in seq.calib}
        if cfg.colourise:
            arrays["rgb"] = kitti_colours(cfg, seq, span, arrays)
    return arrays, finish(arrays, meta, cfg)


def kitti_colours(cfg: PrepareConfig, seq: Any, span: SceneSpan, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Colour from image_2 of frames start-margin..end+margin (P2, Tr; docs/paper-fidelity.md, "Rare classes")."""
    from PIL import Image

    from pc2d.scenes.colour import CameraView, colourise

    t_ref = np.asarray(seq.lidar_poses[span.frames[0]], dtype=np.float64)
    tr, p2 = np.asarray(seq.calib["Tr"], np.float64), np.asarray(seq.calib["P2"], np.float64)[:3]
    lo, hi = max(span.start - cfg.colour_frame_margin, 0), min(span.end + cfg.colour_frame_margin, seq.num_scans - 1)

    def views():  # scene -> LiDAR of frame j -> camera 0 (Tr); P2 projects camera-0 points into image_2
        for j in range(lo, hi + 1, cfg.colour_frame_step):
            path = Path(seq.image_path(j))
            if not path.exists():
                raise DataError(path, "camera image missing (needed by colourise=true)")
            scene_to_lidar = np.linalg.inv(seq.lidar_poses[j]) @ t_ref
            yield CameraView(np.asarray(Image.open(path).convert("RGB")), tr @ scene_to_lidar, p2)

    return colourise(arrays["points"], arrays["intensity"], views(), cfg.colour_depth_margin,
                     cfg.colour_max_depth, cfg.colour_point_size)


def kitti_jobs(cfg: PrepareConfig) -> list[Job]:
    """Every scene of the selected sequences."""
    jobs = []
    for seq_name in select_sequences(cfg):
        seq = open_sequence(cfg, seq_name)
        for span in sequence_scenes(seq_name, seq.num_scans, cfg.scans_per_scene, cfg.extension, cfg.extension_step):
            jobs.append(Job(span.name, lambda seq=seq, span=span: kitti_scene(cfg, seq, span)))
    return jobs


# ---------------------------------------------------------------- nuScenes


def nuscenes_scene(cfg: PrepareConfig, reader: Any, name: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One nuScenes scene: all LIDAR_TOP sweeps in the first sweep's frame; key-frame GT propagated by K-NN."""
    sweeps = reader.sweeps(name)
    if not sweeps:
        raise DataError(Path(cfg.root), f"scene {name} has no LIDAR_TOP sweeps")
    poses = relative_poses(np.stack([s.lidar_to_world for s in sweeps]))

    def load(i: int) -> tuple[np.ndarray, np.ndarray | None]:
        s = sweeps[i]
        return reader.points(s), (reader.labels(s) if s.is_key_frame else None)

    arrays = assemble(load, poses, cfg, scene_pass=False, remission_scale=255.0,
                      paths=lambda i: f"lidarseg of {sweeps[i].token}")
    arrays["labels"], arrays["label_source"] = propagate_labels(arrays["points"], arrays["labels"],
                                                                arrays["label_source"], cfg.propagate_k)
    if cfg.colourise:
        arrays["rgb"] = nuscenes_colours(cfg, reader, name, sweeps[0].lidar_to_world, arrays)
    meta: dict[str, Any] = {
        "dataset": "nuscenes", "name": name, "sequence": name, "nuscenes_version": cfg.nuscenes_version,
        "scans": [s.token for s in sweeps], "frames": [0, len(sweeps) - 1],
        "timestamps_us": [int(s.timestamp_us) for s in sweeps],
        "key_frame": [bool(s.is_key_frame) for s in sweeps], "propagation": {"k": cfg.propagate_k, "vote": "majority"},
        **settings_meta(cfg),
    }
    return arrays, finish(arrays, meta, cfg)


def nuscenes_colours(cfg: PrepareConfig, reader: Any, name: str, ref_to_world: np.ndarray,
                     arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Colour from every image of the ``colour_cameras`` in priority order, as the authors do (docs/paper-fidelity.md,
    "Rare classes"); a channel the dataset lacks is skipped, so a CAM_FRONT-only dataset colourises from it alone."""
    from PIL import Image

    from pc2d.scenes.colour import CameraView, colourise_by_priority

    channels = [reader.cameras(name, channel)[:: cfg.colour_frame_step] for channel in cfg.colour_cameras]
    channels = [cams for cams in channels if cams]
    if not channels:
        raise DataError(Path(cfg.root), f"scene {name} has no images of {', '.join(cfg.colour_cameras)} "
                                        "(needed by colourise=true)")

    def views(cams):
        for c in cams:
            if not Path(c.path).exists():
                raise DataError(c.path, "camera image missing (needed by colourise=true)")
            projection = np.c_[np.asarray(c.intrinsic, np.float64), np.zeros(3)]
            yield CameraView(np.asarray(Image.open(c.path).convert("RGB")),
                             np.linalg.inv(c.camera_to_world) @ ref_to_world, projection)

    return colourise_by_priority(arrays["points"], arrays["intensity"], [views(cams) for cams in channels],
                                 cfg.colour_depth_margin, cfg.colour_max_depth, cfg.colour_point_size)


def nuscenes_jobs(cfg: PrepareConfig) -> list[Job]:
    from pc2d.datasets.nuscenes import NuScenesReader

    reader = NuScenesReader(cfg.root, cfg.nuscenes_version)
    known = set(reader.scene_names())
    names = select_sequences(cfg, sorted(known))
    unknown = [n for n in names if n not in known]
    if unknown:
        raise DataError(Path(cfg.root), f"unknown nuScenes scenes {', '.join(unknown)} "
                                        f"(it has: {', '.join(sorted(known)[:8])})")
    return [Job(n, lambda n=n: nuscenes_scene(cfg, reader, n)) for n in names]


# ---------------------------------------------------------------- selection and the driver


def kitti_sequences(cfg: PrepareConfig) -> list[str]:
    """The sequences of a SemanticKITTI/SynLiDAR root, or the one sequence of a scan folder."""
    from pc2d.formats import get_format

    return get_format(cfg.dataset).open(cfg.root).groups()


def select_sequences(cfg: PrepareConfig, available: list[str] | None = None) -> list[str]:
    """Explicit ``sequences``, else the named split intersected with what the dataset holds, else all."""
    if available is None:
        available = kitti_sequences(cfg)
    if cfg.sequences:
        return [str(s) for s in cfg.sequences]
    if cfg.split == "all":
        return available
    from pc2d.datasets.splits import get_split

    wanted = set(get_split(cfg.dataset, cfg.split))
    chosen = [s for s in available if s in wanted]
    if not chosen:
        raise DataError(Path(cfg.root), f"holds no {cfg.dataset} {cfg.split}-split sequence (it has: "
                                        f"{', '.join(available[:8]) or 'none'}); pass --split all or --sequences")
    return chosen


RECORD = "prepare.json"


def fingerprint(cfg: PrepareConfig) -> dict[str, Any]:
    """What makes a scene: every setting and the dataset root, not which sequences are selected."""
    fp = {k: v for k, v in to_dict(cfg).items() if k not in ("out", "split", "sequences")}
    fp["root"] = str(Path(cfg.root).resolve())
    return fp


def check_output(cfg: PrepareConfig, force: bool) -> None:
    """Refuse a folder of scenes prepared with other settings (``force``: remove them)."""
    from pc2d.rerun import check_fingerprint

    out = Path(cfg.out)
    scenes = [p.parent for p in out.glob("*/meta.json")]
    check_fingerprint(out / RECORD, fingerprint(cfg), force, [*scenes, out / RECORD], "prepared scenes")


def write_record(cfg: PrepareConfig) -> None:
    """Record the settings of the folder's scenes (before its first scene is written)."""
    from pc2d.io import write_json

    write_json(Path(cfg.out) / RECORD, {"fingerprint": fingerprint(cfg)})


def prepare_dataset(cfg: PrepareConfig, progress: bool = True, force: bool = False) -> list[Path]:
    """Prepare every selected scene into ``cfg.out/<scene name>/``; finished scenes are skipped (resume).

    A folder prepared with other settings is refused (``force``: its scenes are removed first).
    """
    from pc2d.rerun import output_lock

    if not cfg.root or not cfg.out:
        raise ConfigError("prepare needs root and out")
    with output_lock(cfg.out):
        return _prepare(cfg, progress, force)


def _prepare(cfg: PrepareConfig, progress: bool, force: bool) -> list[Path]:
    from tqdm import tqdm

    if cfg.colourise and cfg.dataset == "synlidar":
        raise ConfigError("colourise: SynLiDAR has no camera images")
    jobs = nuscenes_jobs(cfg) if cfg.dataset == "nuscenes" else kitti_jobs(cfg)
    check_output(cfg, force)
    out = Path(cfg.out)
    paths, empty = [], 0
    for job in tqdm(jobs, desc=f"prepare {cfg.dataset}", unit="scene", disable=not progress):
        path = out / job.name
        if not is_complete(path):
            try:
                arrays, meta = job.build()
            except EmptySceneError as e:
                warn(e.path, f"scene {job.name} skipped: {e.problem}")
                empty += 1
                continue
            if not (out / RECORD).exists():
                write_record(cfg)
            write_scene(path, arrays, meta)
        paths.append(path)
    if empty:
        warn(out, f"{empty} of {len(jobs)} scene(s) skipped because no point was left in them")
    if not paths:
        raise DataError(Path(cfg.root), "no scene with points: every scan is empty or cropped away "
                                        "(check the scans and the crop settings radius_close/box_far)")
    return paths
