"""`prepare` end to end on tiny hand-built datasets in native format (SemanticKITTI, SynLiDAR, nuScenes)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.datasets import semantickitti as sk
from pc2d.errors import DataError
from pc2d.scenes import prepare as prep
from pc2d.scenes.config import PrepareConfig
from pc2d.scenes.scene import Scene

NUM_SCANS = 7
TR = np.array([[0, -1, 0, 0.1], [0, 0, -1, -0.05], [1, 0, 0, -0.3], [0, 0, 0, 1.0]])  # LiDAR -> camera 0


def world_points() -> np.ndarray:
    """A static world: a ground grid and a wall, with a remission per point."""
    g = np.stack(np.meshgrid(np.arange(90, 110, 0.5), np.arange(14, 26, 0.5)), -1).reshape(-1, 2)
    ground = np.c_[g, np.full(len(g), -1.7)]
    w = np.stack(np.meshgrid(np.arange(90, 110, 0.5), np.arange(-1.5, 3, 0.5)), -1).reshape(-1, 2)
    wall = np.c_[w[:, 0], np.full(len(w), 27.0), w[:, 1]]
    return np.concatenate([ground, wall])


def lidar_pose(i: int) -> np.ndarray:
    a = np.deg2rad(3.0 * i)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    T[:3, 3] = [100.0 + 0.8 * i, 20.0 + 0.1 * i, 0.3]
    return T


def scan(i: int) -> tuple[np.ndarray, np.ndarray]:
    """Scan i in its sensor frame: the world points it sees, plus two below-ground noise points (cropped)."""
    world = world_points()
    local = (world - lidar_pose(i)[:3, 3]) @ lidar_pose(i)[:3, :3]
    local = np.r_[local, [[3.0, 0.0, -3.0], [4.0, 1.0, -2.5]]]
    rem = np.linspace(0, 1, len(local)) ** (1 + i % 3)
    labels = np.where(local[:, 2] < -2.2, 0, np.where(np.arange(len(local)) < len(world) - 9 * 40, 40, 50))
    return np.c_[local, rem].astype(np.float32), labels


def write_sequence(root: Path, seq: str = "00", lidar_frame: bool = False) -> Path:
    d = root / "sequences" / seq
    for i in range(NUM_SCANS):
        pts, lab = scan(i)
        sk.write_points(d / "velodyne" / f"{i:06d}.bin", pts)
        sk.write_labels(d / "labels" / f"{i:06d}.label", lab, np.full(len(lab), 3))
    poses = np.stack([lidar_pose(i) for i in range(NUM_SCANS)])
    sk.write_poses(d / "poses.txt", poses if lidar_frame else sk.lidar_to_camera_poses(poses, TR))
    if not lidar_frame:
        p2 = np.array([[50.0, 0, 32, 0.5], [0, 50.0, 16, 0], [0, 0, 1, 0.0]])
        sk.write_calib(d / "calib.txt", {"P0": p2, "P1": p2, "P2": p2, "P3": p2, "Tr": TR})
    return root


@pytest.fixture
def sk_root(tmp_path: Path) -> Path:
    return write_sequence(tmp_path / "sk")


def cfg_for(root: Path, out: Path, **kw) -> PrepareConfig:
    return PrepareConfig(**{"dataset": "semantickitti", "root": str(root), "out": str(out), "scans_per_scene": 3,
                            "normals_knn": 8, "normals_voxel": 0.1, **kw})


def test_semantickitti_scenes_are_registered_cropped_and_documented(sk_root: Path, tmp_path: Path) -> None:
    paths = prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out"), progress=False)
    assert [p.name for p in paths] == ["00_000000_000002", "00_000003_000006"]  # 1 scan left: merged
    s = Scene.load(paths[1])
    n_world = len(world_points())
    assert s.scans == ["000003", "000004", "000005", "000006"] and s.meta["frames"] == [3, 6]
    assert s.num_points == 4 * n_world and s.scan_sizes.tolist() == [n_world + 2] * 4  # noise points cropped
    # registration: the same static world point from every scan lands on one place of the scene frame
    pts = np.asarray(s.points).reshape(4, n_world, 3)
    np.testing.assert_allclose(pts, np.broadcast_to(pts[0], pts.shape), atol=1e-4)
    np.testing.assert_allclose(s.poses[0], np.eye(4), atol=1e-12)
    # sensor origin = relative translation (not the absolute one of the authors' release)
    expected = (np.linalg.inv(lidar_pose(3)) @ lidar_pose(5))[:3, 3]
    np.testing.assert_allclose(s.sensor_origins()[2 * n_world], expected, atol=1e-5)
    assert set(np.unique(s.labels).tolist()) == {40, 50} and (np.asarray(s.label_source) == 1).all()
    assert 0 <= s.intensity.min() and s.intensity.max() == pytest.approx(245 / 255)
    assert s.meta["crop"]["box_far"][2] == [-2.2, 1000.0] and s.meta["calib"]["Tr"] == TR.tolist()
    assert s.meta["counts"] == {"points": 4 * n_world, "original_points": 4 * (n_world + 2), "scans": 4,
                                "annotated": 4 * n_world, "propagated": 0, "unlabelled": 0}
    # normals: ground normals point up (toward the sensors), unit length
    n = np.asarray(s.normals)
    ground = np.asarray(s.labels) == 40
    assert (n[ground, 2] > 0.99).all() and np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)


def test_scene_to_scan_maps_invert_exactly(sk_root: Path, tmp_path: Path) -> None:
    (path, _) = prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out"), progress=False)
    s = Scene.load(path)
    for i in range(len(s.scans)):
        pts, lab = scan(i)
        back = s.scan_values(s.labels, i, fill=-1)
        assert back.tolist() == np.where(pts[:, 2] < -2.2, -1, lab).tolist()
        scene_xyz = s.scan_values(np.asarray(s.points), i, fill=np.nan)
        local = (scene_xyz - s.poses[i][:3, 3]) @ s.poses[i][:3, :3]  # back to scan i's frame: R^T (p - t)
        kept = pts[:, 2] >= -2.2
        np.testing.assert_allclose(local[kept], pts[kept, :3], atol=1e-4)
        assert np.isnan(local[~kept]).all()


def test_resume_skips_finished_scenes(sk_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = cfg_for(sk_root, tmp_path / "out")
    first = prep.prepare_dataset(cfg, progress=False)
    stamp = (first[0] / "points.npy").stat().st_mtime_ns
    monkeypatch.setattr(prep, "kitti_scene", lambda *a: pytest.fail("a finished scene was rebuilt"))
    assert prep.prepare_dataset(cfg, progress=False) == first
    assert (first[0] / "points.npy").stat().st_mtime_ns == stamp


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "velodyne" / "000004.bin").unlink(), "missing from the sequence"),
    (lambda d: (d / "velodyne" / "000006.bin").unlink(), "has 7 poses for 6 scans"),
    (lambda d: sk.write_labels(d / "labels" / "000004.label", np.zeros(5)), "has 5 labels"),
    (lambda d: (d / "labels" / "000004.label").unlink(), "missing"),
    (lambda d: (d / "poses.txt").write_text("".join((d / "poses.txt").read_text().splitlines(True)[:5])),
     "has 5 poses"),
])
def test_bad_input_is_one_clear_error_and_leaves_no_scene(sk_root: Path, tmp_path: Path, damage, message) -> None:
    damage(sk_root / "sequences" / "00")
    out = tmp_path / "out"
    with pytest.raises(DataError, match=message):
        prep.prepare_dataset(cfg_for(sk_root, out, scans_per_scene=7), progress=False)
    assert not out.exists() or list(out.iterdir()) == []


def test_a_sequence_without_labels_gives_unlabelled_points(sk_root: Path, tmp_path: Path) -> None:
    import shutil

    shutil.rmtree(sk_root / "sequences" / "00" / "labels")  # like SemanticKITTI's test sequences 11-21
    (path, _) = prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out", normals=False), progress=False)
    s = Scene.load(path)
    assert (np.asarray(s.labels) == 0).all() and (np.asarray(s.label_source) == 0).all()
    assert s.meta["counts"]["unlabelled"] == s.num_points


def test_a_split_the_root_does_not_hold_is_an_error(sk_root: Path, tmp_path: Path) -> None:
    with pytest.raises(DataError, match="holds no semantickitti val-split sequence"):
        prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out", split="val"), progress=False)
    assert [p.name for p in prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out", split="train",
                                                         normals=False), progress=False)][0] == "00_000000_000002"


def test_synlidar_uses_lidar_poses_as_they_are(tmp_path: Path) -> None:
    root = write_sequence(tmp_path / "sl", "05", lidar_frame=True)
    for i in range(NUM_SCANS):  # SynLiDAR ids (SemanticKITTI's 40 and 50 are unknown to SynLiDAR)
        sk.write_labels(root / "sequences/05/labels" / f"{i:06d}.label", np.minimum(scan(i)[1], 2))
    (path,) = prep.prepare_dataset(cfg_for(root, tmp_path / "out", dataset="synlidar", scans_per_scene=7,
                                           normals=False, equalise=False), progress=False)
    s = Scene.load(path)
    assert s.name == "05_000000_000006" and not s.has("normals") and "calib" not in s.meta
    kept = scan(0)[0][:, 2] >= -2.2
    np.testing.assert_array_equal(s.intensity[: kept.sum()], scan(0)[0][kept, 3])  # no equalisation: remission
    pts = np.asarray(s.points).reshape(NUM_SCANS, -1, 3)
    np.testing.assert_allclose(pts, np.broadcast_to(pts[0], pts.shape), atol=1e-4)


def test_extension_scans_come_first_and_are_flagged(sk_root: Path, tmp_path: Path) -> None:
    paths = prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out", extension=2, extension_step=1,
                                         normals=False), progress=False)
    s = Scene.load(paths[1])
    assert s.scans == ["000001", "000002", "000003", "000004", "000005", "000006"]
    assert s.meta["extension"] == [True, True, False, False, False, False]
    np.testing.assert_allclose(s.poses[0], np.eye(4), atol=1e-12)  # the first extension scan is the frame


def test_colourise_reads_image_2_through_p2_and_tr(sk_root: Path, tmp_path: Path) -> None:
    from PIL import Image

    d = sk_root / "sequences" / "00"
    for i in range(NUM_SCANS):
        img = np.zeros((32, 64, 3), np.uint8)
        img[..., 0] = 200
        (d / "image_2").mkdir(exist_ok=True)
        Image.fromarray(img).save(d / "image_2" / f"{i:06d}.png")
    (path, _) = prep.prepare_dataset(cfg_for(sk_root, tmp_path / "out", colourise=True, normals=False),
                                     progress=False)
    s = Scene.load(path)
    rgb = np.asarray(s.array("rgb"))
    coloured = (rgb == [200, 0, 0]).all(axis=1)
    grey = (rgb[:, 0] == rgb[:, 1]) & (rgb[:, 1] == rgb[:, 2])
    assert coloured.any() and (coloured | grey).all()
    # the camera looks along LiDAR +x: points behind every sensor of frames 0..6 are never coloured
    assert coloured.sum() > 100 and not coloured[np.asarray(s.points)[:, 0] < -1].any()


class FakeNuScenes:
    """The NuScenesReader interface on three sweeps (sweep 1 is the key frame)."""

    def __init__(self) -> None:
        self.data = [scan(i) for i in range(3)]
        self.infos = [SimpleNamespace(token=f"tok{i}", path=f"s{i}.pcd.bin", timestamp_us=1000 * i,
                                      is_key_frame=i == 1, lidar_to_world=lidar_pose(i)) for i in range(3)]

    def scene_names(self) -> list[str]:
        return ["scene-0001"]

    def sweeps(self, name: str) -> list:
        return self.infos

    def points(self, sweep) -> np.ndarray:
        p = self.data[int(sweep.token[-1])][0].copy()
        p[:, 3] *= 255
        return p

    def labels(self, sweep) -> np.ndarray:  # lidarseg ids (SemanticKITTI's 40 and 50 are unknown to nuScenes)
        return np.minimum(self.data[int(sweep.token[-1])][1], 24).astype(np.uint8)


def test_nuscenes_key_frame_labels_are_propagated_to_sweeps(tmp_path: Path) -> None:
    assert PrepareConfig(dataset="nuscenes").crop() == (2.0, [[-1000, 1000], [-1000, 1000], [-2.5, 1000]])
    cfg = PrepareConfig(dataset="nuscenes", root=str(tmp_path), out=str(tmp_path / "out"), normals=False,
                        radius_close=0.0, box_far=[[-1000, 1000], [-1000, 1000], [-2.4, 1000]])
    arrays, meta = prep.nuscenes_scene(cfg, FakeNuScenes(), "scene-0001")
    src = arrays["label_source"].reshape(3, -1)
    assert (src[1] == 1).all() and (src[[0, 2]] == 2).all()
    assert (arrays["labels"].reshape(3, -1) == arrays["labels"].reshape(3, -1)[1]).all()  # same world points
    assert meta["key_frame"] == [False, True, False] and meta["scans"] == ["tok0", "tok1", "tok2"]
    assert meta["crop"]["box_far"][2] == [-2.4, 1000] and meta["equalisation"]["passes"] == "per-scan"
    # per-sweep equalisation only: every sweep reaches the top of [0, 245/255] on its own
    assert all(v.max() == pytest.approx(245 / 255) for v in np.split(arrays["intensity"], 3))


def test_cli_prepare_info_and_export_las(sk_root: Path, tmp_path: Path) -> None:
    import laspy

    runner = CliRunner()
    out = tmp_path / "out"
    r = runner.invoke(app, ["prepare", "--dataset", "semantickitti", "--root", str(sk_root), "--out", str(out),
                            "--preset", "tiny", "--quiet", "scans_per_scene=7"])
    assert r.exit_code == 0, r.output
    scene_dir = out / "00_000000_000006"
    r = runner.invoke(app, ["scene", "info", str(scene_dir)])
    assert r.exit_code == 0 and "00_000000_000006" in r.output and "40:" in r.output
    s = Scene.load(scene_dir)
    pseudo = np.arange(s.num_points) % 40
    np.save(tmp_path / "pseudo.npy", pseudo)
    r = runner.invoke(app, ["scene", "export-las", str(scene_dir), str(tmp_path / "s.las"),
                            "--labels", str(tmp_path / "pseudo.npy")])
    assert r.exit_code == 0, r.output
    las = laspy.read(tmp_path / "s.las")
    assert las.header.version.minor == 2 and len(las.points) == s.num_points
    np.testing.assert_allclose(np.c_[las.x, las.y, las.z], s.points, atol=1e-4)
    assert np.asarray(las.label).tolist() == pseudo.tolist()
    assert np.asarray(las.classification).tolist() == np.where(pseudo < 32, pseudo, 0).tolist()
    assert np.asarray(las.intensity).tolist() == (np.asarray(s.intensity) * 65535).astype(np.uint16).tolist()


def test_nuscenes_end_to_end_through_the_devkit(tmp_path: Path) -> None:
    from pc2d.sim.nuscenes_writer import NuCamera, NuImage, NuScene, NuSweep, write_nuscenes

    red = np.zeros((32, 64, 3), np.uint8)
    red[..., 0] = 220
    sweeps = []
    for i in range(4):
        pts, lab = scan(i)
        pts = np.c_[pts[:, :3], pts[:, 3] * 255, np.zeros(len(pts))].astype(np.float32)
        key = i % 2 == 0
        sweeps.append(NuSweep(points=pts, ego_to_world=lidar_pose(i), timestamp_us=10**6 + 50_000 * i,
                              is_key_frame=key, labels=np.where(lab == 40, 24, 28).astype(np.uint8) if key else None,
                              images={"CAM_FRONT": NuImage(red)}))
    cam_to_ego = np.eye(4)
    cam_to_ego[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # camera z = ego x (forward)
    camera = NuCamera(camera_to_ego=cam_to_ego, intrinsic=np.array([[50.0, 0, 32], [0, 50, 16], [0, 0, 1]]),
                      width=64, height=32)
    root = tmp_path / "ns"
    write_nuscenes(root, [NuScene("scene-0001", "pc2d-town", np.eye(4), sweeps, [camera])])
    cfg = PrepareConfig(dataset="nuscenes", root=str(root), out=str(tmp_path / "out"), normals_voxel=0.1,
                        colourise=True)
    (path,) = prep.prepare_dataset(cfg, progress=False)
    s = Scene.load(path)
    assert s.name == "scene-0001" and s.meta["key_frame"] == [True, False, True, False]
    src = np.asarray(s.label_source)
    sweep_of = np.asarray(s.scan_index)
    assert (src[np.isin(sweep_of, [0, 2])] == 1).all() and (src[np.isin(sweep_of, [1, 3])] == 2).all()
    assert set(np.unique(s.labels).tolist()) <= {24, 28}
    np.testing.assert_allclose(s.poses[1], np.linalg.inv(lidar_pose(0)) @ lidar_pose(1), atol=1e-6)
    # the crop removed the 2 m cube and z < -2.5 in every sweep's own frame
    for i in range(4):
        pts = scan(i)[0]
        kept = ~np.all(np.abs(pts[:, :3]) < 2, axis=1) & (pts[:, 2] >= -2.5)
        assert (sweep_of == i).sum() == kept.sum()
    rgb = np.asarray(s.array("rgb"))
    red_pts = (rgb == [220, 0, 0]).all(axis=1)
    assert red_pts.sum() > 100 and (red_pts | (rgb[:, 0] == rgb[:, 2])).all()
