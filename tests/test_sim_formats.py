"""The synthetic datasets are read by the real readers: the nuScenes devkit, the SemanticKITTI/SynLiDAR readers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pc2d.datasets import semantickitti, synlidar
from pc2d.datasets.nuscenes import NuScenesReader
from pc2d.sim.classes import ID, WORLD_CLASSES, raw_ids
from pc2d.taxonomy import get_raw_system


def test_world_classes_map_to_raw_ids_of_every_format() -> None:
    every = np.arange(len(WORLD_CLASSES))
    for fmt in ("semantickitti", "nuscenes", "synlidar"):
        known = set(get_raw_system(fmt).ids.tolist())
        for moving in (0, 1):
            assert set(raw_ids(fmt, every, np.full(len(every), moving)).tolist()) <= known
    car, person, sign = ID["car"], ID["pedestrian"], ID["traffic_sign"]
    sk = raw_ids("semantickitti", np.array([car, car, person, sign]), np.array([0, 1, 1, 0]))
    assert sk.tolist() == [10, 252, 254, 81]
    assert raw_ids("nuscenes", np.array([car, person, ID["bus"], ID["lane_marking"]])).tolist() == [17, 2, 16, 24]
    assert raw_ids("synlidar", np.array([car, ID["trunk"], sign, ID["pole"]])).tolist() == [1, 21, 23, 24]


def test_riders_take_their_two_wheelers_class_in_nuscenes_and_their_own_in_semantickitti() -> None:
    """nuScenes boxes a rider with its bicycle or motorcycle (so common10 bicycle / motorcycle); SemanticKITTI
    labels riders bicyclist / motorcyclist (common10: ignored)."""
    from pc2d.taxonomy import get_mapping, get_system

    kinds = np.array([ID[k] for k in ("bicyclist", "ridden_bicycle", "motorcyclist", "ridden_motorcycle", "pedestrian",
                                      "bicycle")])
    ns, sk = raw_ids("nuscenes", kinds), raw_ids("semantickitti", kinds)
    assert ns.tolist() == [14, 14, 21, 21, 2, 14]
    assert sk.tolist() == [31, 31, 32, 32, 30, 11]
    classes = get_system("common10").classes
    assert [classes[i] for i in get_mapping("nuscenes", "common10")(ns)] == [
        "bicycle", "bicycle", "motorcycle", "motorcycle", "pedestrian", "bicycle"]
    assert [classes[i] for i in get_mapping("semantickitti", "common10")(sk)] == [classes[0]] * 4 + [
        "pedestrian", "bicycle"]


def test_nuscenes_devkit_iterates_scenes_samples_sweeps_and_lidarseg(ns_tiny) -> None:
    from nuscenes.nuscenes import NuScenes
    from nuscenes.utils.data_classes import LidarPointCloud

    nusc = NuScenes(version="v1.0-mini", dataroot=str(ns_tiny), verbose=False)
    assert [s["name"] for s in nusc.scene] == ["scene-0757"]
    scene = nusc.scene[0]
    sample = nusc.get("sample", scene["first_sample_token"])
    samples, sweeps = [sample], []
    while sample["next"]:
        sample = nusc.get("sample", sample["next"])
        samples.append(sample)
    assert len(samples) == scene["nbr_samples"] == 3
    sd = nusc.get("sample_data", samples[0]["data"]["LIDAR_TOP"])
    while True:
        sweeps.append(sd)
        if not sd["next"]:
            break
        sd = nusc.get("sample_data", sd["next"])
    assert len(sweeps) == 21 and [s["is_key_frame"] for s in sweeps].count(True) == 3
    stamps = np.array([s["timestamp"] for s in sweeps])
    assert np.all(np.diff(stamps) == 50_000)  # 20 Hz
    known = set(get_raw_system("nuscenes").ids.tolist())
    for s in samples:
        token = s["data"]["LIDAR_TOP"]
        pc = LidarPointCloud.from_file(str(ns_tiny / nusc.get("sample_data", token)["filename"]))
        labels = np.fromfile(ns_tiny / nusc.get("lidarseg", token)["filename"], dtype=np.uint8)
        assert labels.shape == (pc.points.shape[1],) and set(labels.tolist()) <= known
        assert "CAM_FRONT" in s["data"]
        raw = np.fromfile(ns_tiny / nusc.get("sample_data", token)["filename"], dtype=np.float32).reshape(-1, 5)
        assert np.all(raw[:, 3] == np.round(raw[:, 3])) and 0 <= raw[:, 3].min() and raw[:, 3].max() <= 255
        assert set(np.unique(raw[:, 4]).astype(int).tolist()) <= set(range(32))
    assert {r["sample_data_token"] for r in nusc.lidarseg} == {s["data"]["LIDAR_TOP"] for s in samples}
    reader = NuScenesReader(ns_tiny)
    infos = reader.sweeps("scene-0757")
    assert len(infos) == 21 and sum(reader.labels(i) is not None for i in infos) == 3


def test_nuscenes_sim_writes_the_six_cameras_the_devkit_reads(ns_tiny, ns_six) -> None:
    from nuscenes.nuscenes import NuScenes
    from PIL import Image

    from pc2d.datasets.nuscenes import CAMERAS, pose_to_matrix

    nusc = NuScenes(version="v1.0-mini", dataroot=str(ns_six), verbose=False)
    assert {s["channel"] for s in nusc.sensor} == {"LIDAR_TOP", *CAMERAS}
    reader = NuScenesReader(ns_six)
    for channel, mount in CAMERAS.items():
        for sample in nusc.sample:
            sd = nusc.get("sample_data", sample["data"][channel])
            path, _, K = nusc.get_sample_data(sd["token"])
            assert sd["channel"] == channel and sd["filename"].startswith(f"samples/{channel}/")
            assert Image.open(path).size == (sd["width"], sd["height"]) == (240, 135)
            assert K[0, 0] == 1266.0 * 0.15 * mount.focal_scale and K[0, 2] == (240 - 1) / 2
        cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
        axis = pose_to_matrix(cs["translation"], cs["rotation"])[:3, 2]  # the optical axis in the ego frame
        yaw = np.deg2rad(mount.yaw_deg)
        np.testing.assert_allclose(axis, [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-9)
        cams = reader.cameras("scene-0757", channel)
        assert len(cams) == 3 and all(c.mask_path is not None for c in cams)
    # more cameras leave the LiDAR and CAM_FRONT as they were, byte for byte
    for folder in ("samples/LIDAR_TOP", "sweeps/LIDAR_TOP", "samples/CAM_FRONT"):
        old, new = sorted((ns_tiny / folder).iterdir()), sorted((ns_six / folder).iterdir())
        assert [f.name for f in old] == [f.name for f in new]
        assert all(a.read_bytes() == b.read_bytes() for a, b in zip(old, new))


def test_semantickitti_reader_reads_semantickitti_and_synlidar(sk_tiny, sl_tiny) -> None:
    seq = semantickitti.Sequence(sk_tiny, "00")
    assert seq.num_scans == 12 and len(seq.lidar_poses) == 12
    np.testing.assert_allclose(seq.lidar_poses[0], np.eye(4), atol=1e-9)
    sk_known = set(get_raw_system("semantickitti").ids.tolist())
    for i in (0, 11):
        points, labels = seq.points(i), seq.labels(i)
        assert points.shape[1] == 4 and len(labels) == len(points) > 1000
        assert 0 <= points[:, 3].min() and points[:, 3].max() <= 1
        assert set(np.unique(labels).tolist()) <= sk_known
        mask = semantickitti.read_image_labels(seq.image_label_path(i))
        assert set(np.unique(mask).tolist()) <= sk_known
        assert seq.image_path(i).exists()
    assert {"P0", "P1", "P2", "P3", "Tr"} <= set(seq.calib)
    sl = synlidar.Sequence(sl_tiny, "00")
    assert sl.num_scans == 12 and not (sl_tiny / "sequences" / "00" / "calib.txt").exists()
    sl_known = set(get_raw_system("synlidar").ids.tolist())
    labels = sl.labels(5)
    assert len(labels) == len(sl.points(5)) and set(np.unique(labels).tolist()) <= sl_known
    meta = json.loads((sk_tiny / "pc2d_simulation.json").read_text())
    assert meta["config"]["format"] == "semantickitti" and meta["config"]["lidar"]["beams"] == 64


def test_rare_classes_exist_in_labels_and_camera_masks(sk_tiny) -> None:
    seq = semantickitti.Sequence(sk_tiny, "00")
    labels = np.concatenate([seq.labels(i) for i in range(seq.num_scans)])
    masks = np.stack([semantickitti.read_image_labels(seq.image_label_path(i)) for i in range(seq.num_scans)])
    for raw in (81, 60):  # traffic-sign, lane-marking: the rare-class experiment's two classes
        assert (labels == raw).sum() > 0 and (masks == raw).sum() > 0


@pytest.mark.parametrize("fmt", ["semantickitti", "nuscenes", "synlidar"])
def test_domains_differ_in_sensor_and_style(fmt) -> None:
    from pc2d.sim.config import load_sim_config

    cfg = load_sim_config(fmt, "demo")
    beams = {"semantickitti": 64, "nuscenes": 32, "synlidar": 64}[fmt]
    assert cfg.lidar.beams == beams and cfg.format == fmt
    nu = load_sim_config("nuscenes", None)
    sk = load_sim_config("semantickitti", None)
    assert nu.style.road_width[0] > sk.style.road_width[1] and nu.style.building_height[0] > sk.style.building_height[0]
    assert nu.lidar.intensity_scale == 255 and sk.lidar.intensity_scale == 1
