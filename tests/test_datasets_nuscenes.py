"""nuScenes writer -> official devkit -> reader: tables, links, pose chain, lidarseg, camera, errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from pc2d.datasets import nuscenes as ns
from pc2d.sim import nuscenes_writer as nw
from pc2d.errors import DataError
from pc2d.sim.meshes import pose
from pc2d.taxonomy import get_raw_system


def _rz(deg: float, t: tuple[float, float, float]) -> np.ndarray:
    """Rotation of ``deg`` degrees about z, then translation ``t``."""
    return pose(*t, yaw=np.deg2rad(deg))


KEYS = (0, 3)  # 5 sweeps at 20 Hz-ish, key frames 0 and 3


def make_scene(seed: int = 0) -> nw.NuScene:
    rng = np.random.default_rng(seed)
    sweeps = []
    for i in range(5):
        key = i in KEYS
        n = 10 + i
        pts = rng.random((n, 5)).astype(np.float32)
        sweeps.append(nw.NuSweep(
            points=pts, ego_to_world=_rz(90 * (i == 1), (10.0 + i, 20.0, 0.0)), timestamp_us=1_000_000 + 50_000 * i,
            is_key_frame=key, labels=rng.integers(0, 32, n).astype(np.uint8) if key else None,
            images={"CAM_FRONT": nw.NuImage(rng.integers(0, 255, (6, 8, 3)).astype(np.uint8),
                                            np.full((6, 8), i, dtype=np.uint8))} if i % 2 == 0 else {}))
    camera = nw.NuCamera(camera_to_ego=_rz(0, (1.5, 0, 1.5)), intrinsic=np.array([[4.0, 0, 4], [0, 4, 3], [0, 0, 1]]),
                         width=8, height=6)
    return nw.NuScene(name="scene-0001", location="boston-seaport", lidar_to_ego=_rz(90, (1.0, 0.0, 2.0)),
                      sweeps=sweeps, cameras=[camera])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, nw.NuScene, ns.NuScenesReader]:
    root = tmp_path_factory.mktemp("nuscenes")
    scene = make_scene()
    nw.write_nuscenes(root, [scene])
    return root, scene, ns.NuScenesReader(root)


def test_devkit_loads_all_tables(dataset) -> None:
    root, scene, reader = dataset
    nusc = reader.nusc
    assert reader.version == "v1.0-mini"
    for table in (*ns.TABLES, "lidarseg"):
        assert (root / "v1.0-mini" / f"{table}.json").exists()
    assert [c["index"] for c in nusc.category] == list(range(32))
    assert [c["name"] for c in nusc.category] == list(get_raw_system("nuscenes").names.values())
    assert len(nusc.scene) == 1 and len(nusc.sample) == 2 and len(nusc.lidarseg) == 2
    first, second = nusc.sample
    assert first["next"] == second["token"] and second["prev"] == first["token"] and first["prev"] == ""
    assert nusc.scene[0]["nbr_samples"] == 2 and nusc.scene[0]["first_sample_token"] == first["token"]
    lidar = [sd for sd in nusc.sample_data if sd["channel"] == "LIDAR_TOP"]
    assert [sd["is_key_frame"] for sd in lidar] == [True, False, False, True, False]
    assert [sd["filename"].split("/")[0] for sd in lidar] == ["samples", "sweeps", "sweeps", "samples", "sweeps"]
    assert lidar[1]["sample_token"] == second["token"]  # a sweep belongs to the next key frame
    assert nusc.get("log", nusc.scene[0]["log_token"])["location"] == "boston-seaport"


def test_sweeps_follow_next_with_the_pose_chain(dataset) -> None:
    _, scene, reader = dataset
    sweeps = reader.sweeps("scene-0001")
    assert [s.is_key_frame for s in sweeps] == [True, False, False, True, False]
    assert [s.timestamp_us for s in sweeps] == [1_000_000 + 50_000 * i for i in range(5)]
    # by hand: LiDAR (1,0,0) -> ego: Rz90 -> (0,1,0) + (1,0,2) = (1,1,2) -> world sweep 0: + (10,20,0)
    np.testing.assert_allclose(sweeps[0].lidar_to_world @ [1, 0, 0, 1], [11, 21, 2, 1], atol=1e-9)
    # sweep 1: ego yawed 90 too: (1,1,2) -> (-1,1,2) + (11,20,0) = (10,21,2)
    np.testing.assert_allclose(sweeps[1].lidar_to_world @ [1, 0, 0, 1], [10, 21, 2, 1], atol=1e-9)
    for info, sweep in zip(sweeps, scene.sweeps):
        np.testing.assert_allclose(info.lidar_to_world, sweep.ego_to_world @ scene.lidar_to_ego, atol=1e-9)
    assert [k.token for k in reader.key_frames("scene-0001")] == [sweeps[i].token for i in KEYS]


def test_points_and_lidarseg_round_trip(dataset) -> None:
    root, scene, reader = dataset
    from nuscenes.utils.data_io import load_bin_file

    for info, sweep in zip(reader.sweeps("scene-0001"), scene.sweeps):
        np.testing.assert_array_equal(reader.points(info), sweep.points[:, :4])
        labels = reader.labels(info)
        if sweep.is_key_frame:
            np.testing.assert_array_equal(labels, sweep.labels)
            # as in the real release, a lidarseg record's token is its sample_data token
            record = reader.nusc.get("lidarseg", info.token)
            assert record["filename"] == f"lidarseg/v1.0-mini/{info.token}_lidarseg.bin"
        else:
            assert labels is None
    key = reader.sweeps("scene-0001")[3]
    np.testing.assert_array_equal(load_bin_file(str(reader.label_path(key)), "lidarseg"), scene.sweeps[3].labels)


def test_camera_frames_and_masks(dataset) -> None:
    root, scene, reader = dataset
    from PIL import Image

    cams = reader.cameras("scene-0001")
    assert [c.is_key_frame for c in cams] == [True, False, False]  # images on sweeps 0, 2, 4
    assert cams[0].path.parent.name == "CAM_FRONT" and cams[0].path.parent.parent.name == "samples"
    (camera,) = scene.cameras
    np.testing.assert_allclose(cams[0].intrinsic, camera.intrinsic)
    np.testing.assert_allclose(cams[1].camera_to_world, scene.sweeps[2].ego_to_world @ camera.camera_to_ego)
    assert (cams[0].width, cams[0].height) == (8, 6)
    assert cams[1].mask_path == root / "pc2d_camera_masks" / f"{cams[1].token}.png"
    assert np.asarray(Image.open(cams[1].mask_path)).tolist() == [[2] * 8] * 6
    assert np.asarray(Image.open(cams[0].path)).shape == (6, 8, 3)
    assert reader.nusc.get("sample", reader.nusc.sample[0]["token"])["data"]["CAM_FRONT"] == cams[0].token


def test_same_input_writes_identical_files(tmp_path: Path) -> None:
    nw.write_nuscenes(tmp_path / "a", [make_scene()])
    nw.write_nuscenes(tmp_path / "b", [make_scene()])
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert len(files) > 20
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_prediction_writer(tmp_path: Path) -> None:
    path = ns.write_lidarseg(tmp_path, "abc", np.array([0, 17, 31]))
    assert path == tmp_path / "lidarseg" / "test" / "abc_lidarseg.bin"
    assert np.fromfile(path, dtype=np.uint8).tolist() == [0, 17, 31]
    assert ns.write_lidarseg(tmp_path, "abc", np.array([1]), split="val").parent.name == "val"


def test_root_without_lidarseg(tmp_path: Path) -> None:
    nw.write_nuscenes(tmp_path, [make_scene()])
    (tmp_path / "v1.0-mini" / "lidarseg.json").unlink()
    with pytest.raises(DataError, match="no lidarseg tables: download nuScenes-lidarseg and merge it"):
        ns.NuScenesReader(tmp_path)


def test_old_category_table(tmp_path: Path) -> None:
    nw.write_nuscenes(tmp_path, [make_scene()])
    cat = tmp_path / "v1.0-mini" / "category.json"
    cat.write_text(json.dumps([{k: v for k, v in c.items() if k != "index"} for c in json.loads(cat.read_text())]))
    with pytest.raises(DataError, match="category.json: has no lidarseg 'index' fields"):
        ns.NuScenesReader(tmp_path)


def test_missing_tables_and_versions(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="expected one v1.0-\\* table folder, found none"):
        ns.NuScenesReader(tmp_path)
    nw.write_nuscenes(tmp_path, [make_scene()])
    (tmp_path / "v1.0-mini" / "ego_pose.json").unlink()
    with pytest.raises(DataError, match="missing nuScenes tables: ego_pose"):
        ns.NuScenesReader(tmp_path, "v1.0-mini")


def test_bad_sweep_file(tmp_path: Path) -> None:
    nw.write_nuscenes(tmp_path, [make_scene()])
    reader = ns.NuScenesReader(tmp_path)
    sweep = reader.sweeps("scene-0001")[1]
    sweep.path.write_bytes(b"\0" * 24)
    with pytest.raises(DataError, match="size 24 bytes is not a multiple of 20"):
        reader.points(sweep)
    pts = np.zeros((2, 5), dtype=np.float32)
    pts[0, 2] = np.nan
    sweep.path.write_bytes(pts.tobytes())
    with pytest.raises(DataError, match="1 points have NaN/inf coordinates"):
        reader.points(sweep)
    with pytest.raises(DataError, match="no scene named 'scene-9999'"):
        reader.sweeps("scene-9999")


def test_writer_rejects_bad_scenes(tmp_path: Path) -> None:
    scene = make_scene()
    scene.sweeps = scene.sweeps[1:]
    with pytest.raises(ValueError, match="the first sweep must be a key frame"):
        nw.write_nuscenes(tmp_path, [scene])
    scene = make_scene()
    scene.sweeps[0].labels = scene.sweeps[0].labels[:3]
    with pytest.raises(ValueError, match="one id per point"):
        nw.write_nuscenes(tmp_path, [scene])
