"""The simulated geometry is consistent: poses register static surfaces, movers smear, cameras match the LiDAR."""

from __future__ import annotations

import numpy as np
from PIL import Image

from pc2d.datasets import semantickitti
from pc2d.sim.classes import ID
from pc2d.sim.config import load_sim_config
from pc2d.sim.meshes import quad
from pc2d.sim.sensors import Caster, beam_directions, beam_gains, lidar_scan
from pc2d.sim.simulate import frames, lidar_mount, sequence_world


def _distance(mesh, points: np.ndarray) -> np.ndarray:
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


def _registered(root, fmt: str, scans: list[int]):
    """World-frame points, raw labels and instance ids of some scans, registered with the written poses."""
    cfg = load_sim_config(fmt, "tiny")
    world = sequence_world(cfg, cfg.sequences[0])
    seq = semantickitti.Sequence(root, "00", lidar_frame_poses=fmt == "synlidar")
    first = world.ego_pose(0.0) @ lidar_mount(cfg)  # world <- LiDAR of scan 0 (the sequence frame)
    out = []
    for i in scans:
        T = first @ seq.lidar_poses[i]
        full = semantickitti.read_labels(seq.label_path(i))
        p = seq.points(i)[:, :3].astype(np.float64)
        out.append((p @ T[:3, :3].T + T[:3, 3], full & 0xFFFF, full >> 16))
    return cfg, world, out


def test_static_points_of_two_scans_land_on_the_world_surface(sk_tiny, sl_tiny) -> None:
    cfg, world, scans = _registered(sk_tiny, "semantickitti", [0, 11])
    for points, labels, _ in scans:
        static = labels < 252
        d = _distance(world.static, points[static])
        assert np.median(d) < cfg.lidar.range_noise and d.max() < 6 * cfg.lidar.range_noise
    cfg, world, scans = _registered(sl_tiny, "synlidar", [0, 11])  # noise-free: exact up to float32 ray casting
    for t, (points, _, _) in zip((0.0, 11 / cfg.lidar.rate_hz), scans):
        on_static = _distance(world.static, points)
        d = np.minimum(on_static, _distance(world.dynamic(t, points.mean(0), 1e9), points))
        assert np.quantile(d, 0.99) < 1e-3 and d.max() < 0.05 and (on_static < 1e-3).mean() > 0.5


def test_nuscenes_pose_chain_registers_sweeps_on_the_world_surface(ns_tiny) -> None:
    from pc2d.datasets.nuscenes import NuScenesReader

    cfg = load_sim_config("nuscenes", "tiny")
    world = sequence_world(cfg, cfg.sequences[0])
    reader = NuScenesReader(ns_tiny)
    sweeps = reader.sweeps("scene-0757")
    for k in (0, 15):  # a key frame and a sweep: sensor -> ego -> global with the devkit's records
        T = sweeps[k].lidar_to_world
        p = reader.points(sweeps[k])[:, :3].astype(np.float64) @ T[:3, :3].T + T[:3, 3]
        d = np.minimum(_distance(world.static, p), _distance(world.dynamic(k / cfg.lidar.rate_hz, p.mean(0), 1e9), p))
        assert np.median(d) < cfg.lidar.range_noise and d.max() < 6 * cfg.lidar.range_noise


def test_moving_objects_carry_moving_labels_and_smear_when_registered(sk_tiny) -> None:
    cfg, world, scans = _registered(sk_tiny, "semantickitti", [0, 11])
    (p0, l0, i0), (p1, l1, i1) = scans
    assert (l0 >= 252).sum() > 50 and (l1 >= 252).sum() > 50
    assert set(np.unique(l0[l0 >= 252]).tolist()) <= set(range(252, 260))
    t1 = 11 / cfg.lidar.rate_hz
    moving1 = l1 >= 252
    on_static = _distance(world.static, p1[moving1]) < 0.1
    on_movers = _distance(world.dynamic(t1, p1.mean(0), 1e9), p1[moving1]) < 6 * cfg.lidar.range_noise
    assert on_movers.mean() > 0.99 and on_static.mean() < 0.2
    shifts = [np.linalg.norm(p1[i1 == k].mean(0) - p0[i0 == k].mean(0))
              for k in np.intersect1d(i0[l0 >= 252], i1[l1 >= 252])]
    assert max(shifts) > 1.0  # the same moving instance lies elsewhere in the world: a "shadow" trail


def test_camera_masks_agree_with_lidar_labels(sk_tiny, ns_six) -> None:
    seq = semantickitti.Sequence(sk_tiny, "00")
    P2, Tr = seq.calib["P2"], seq.calib["Tr"]
    agree = []
    for i in (0, 6):
        mask = semantickitti.read_image_labels(seq.image_label_path(i))
        agree.append(_agreement(seq.points(i)[:, :3], seq.labels(i), (P2 @ Tr)[:3], mask))
    assert min(agree) > 0.9
    from nuscenes.nuscenes import NuScenes

    from pc2d.datasets.nuscenes import CAMERAS, pose_to_matrix

    nusc = NuScenes(version="v1.0-mini", dataroot=str(ns_six), verbose=False)
    for sample, channel in ((sample, channel) for sample in nusc.sample for channel in CAMERAS):
        lidar, cam = (nusc.get("sample_data", sample["data"][c]) for c in ("LIDAR_TOP", channel))
        cs_l, cs_c = (nusc.get("calibrated_sensor", s["calibrated_sensor_token"]) for s in (lidar, cam))
        cam_from_lidar = (np.linalg.inv(pose_to_matrix(cs_c["translation"], cs_c["rotation"]))
                          @ pose_to_matrix(cs_l["translation"], cs_l["rotation"]))
        K = np.array(cs_c["camera_intrinsic"])
        P = K @ cam_from_lidar[:3]
        points = np.fromfile(ns_six / lidar["filename"], dtype=np.float32).reshape(-1, 5)[:, :3]
        labels = np.fromfile(ns_six / nusc.get("lidarseg", lidar["token"])["filename"], dtype=np.uint8)
        mask = np.array(Image.open(ns_six / "pc2d_camera_masks" / f"{cam['token']}.png"))
        assert _agreement(points, labels, P, mask) > 0.85


def _agreement(points: np.ndarray, labels: np.ndarray, P: np.ndarray, mask: np.ndarray) -> float:
    """Share of the LiDAR points in front of the camera and inside the image whose label equals the mask's."""
    uvw = np.column_stack([points, np.ones(len(points))]) @ P.T
    front = uvw[:, 2] > 1.0
    u, v = (np.round(uvw[front, :2] / uvw[front, 2:3]).astype(int)).T
    h, w = mask.shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    assert inside.sum() > 200
    return float((mask[v[inside], u[inside]] == labels[front][inside]).mean())


def test_lidar_on_a_flat_ground_hits_every_downward_beam_at_the_mount_height() -> None:
    cfg = load_sim_config("synlidar", None, ["lidar.azimuth_steps=90"]).lidar  # noise-free, no dropout
    ground = quad(np.array([[-500.0, -500, 0], [500, -500, 0], [500, 500, 0], [-500, 500, 0]]), ID["road"],
                  reflectivity=0.5)
    empty = quad(np.zeros((4, 3)), 0)
    sensor = np.eye(4)
    sensor[:3, 3] = (3.0, -2.0, cfg.mount_height)
    scan = lidar_scan(Caster(ground), empty, sensor, cfg, np.random.default_rng(0))
    elev = np.deg2rad(np.linspace(cfg.fov_up_deg, cfg.fov_down_deg, cfg.beams))
    reach = cfg.mount_height / np.sin(-elev[elev < 0])
    expected = ((reach >= cfg.min_range) & (reach <= cfg.max_range)).sum() * cfg.azimuth_steps
    assert len(scan.points) == expected
    np.testing.assert_allclose(scan.points[:, 2], -cfg.mount_height, atol=1e-4)
    r = np.linalg.norm(scan.points, axis=1)
    near, far = scan.intensity[r < 10].mean(), scan.intensity[r > 30].mean()
    assert 0 < far < near <= 1  # the response curve falls off with range and incidence
    dirs, ring = beam_directions(cfg)
    assert dirs.shape == (cfg.beams * cfg.azimuth_steps, 3) and ring.max() == cfg.beams - 1
    assert set(np.unique(scan.ring).tolist()) == set(np.flatnonzero(elev < 0)[reach <= cfg.max_range].tolist())
    hdl64 = load_sim_config("semantickitti", None).lidar
    gains = beam_gains(hdl64)  # uncalibrated lasers: fixed per-beam gains of the sensor model
    assert np.array_equal(gains, beam_gains(hdl64)) and gains.std() > 0.03
    assert np.all(np.abs(gains - 1) <= hdl64.beam_gain_spread) and np.all(beam_gains(cfg) == 1)


def test_frames_follow_the_ego_at_the_configured_rate() -> None:
    cfg = load_sim_config("nuscenes", "tiny", ["num_scans=3", "camera.enabled=false"])
    world = sequence_world(cfg, cfg.sequences[0])
    fr = list(frames(cfg, cfg.sequences[0], world))
    step = np.linalg.norm(fr[1].vehicle[:3, 3] - fr[0].vehicle[:3, 3])
    np.testing.assert_allclose(step, world.ego_speed / cfg.lidar.rate_hz, rtol=0.05)
    mount = np.linalg.inv(fr[0].vehicle) @ fr[0].lidar
    np.testing.assert_allclose(mount[:3, 3], [cfg.lidar.mount_forward, 0, cfg.lidar.mount_height], atol=1e-12)
    np.testing.assert_allclose(fr[0].vehicle[2, 3], world.path.elevation(world.ego_s0), atol=1e-9)  # on the street
    np.testing.assert_allclose(fr[0].lidar[:3, :3] @ [0, 1, 0], fr[0].vehicle[:3, :3] @ [1, 0, 0], atol=1e-12)
