"""Camera model and the four pose families: geometry, heading, determinism, config ranges."""

import numpy as np
import pytest

from pc2d.config import load_config
from pc2d.errors import ConfigError
from pc2d.views.camera import Camera, look_at, pinhole
from pc2d.views.placement import (FAMILIES, PlacementConfig, heading_vectors, object_camera, sample_cameras,
                                  sample_views)
from toy_scene import SENSOR_HEIGHT, toy_arrays


def test_pinhole_and_look_at() -> None:
    K = pinhole(1024, 512, 90.0)
    assert np.allclose(K, [[512, 0, 512], [0, 512, 256], [0, 0, 1]])
    T = look_at([1, 2, 3], [11, 2, 3], [0, 0, 1])
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3))
    cam = Camera(K, T, 1024, 512)
    u, v, z = cam.project(np.array([[11.0, 2.0, 3.0], [11.0, 1.0, 4.0]]))
    assert (u[0], v[0], z[0]) == pytest.approx((512, 256, 10))
    assert u[1] > 512 and v[1] < 256  # world -y is image right, world +z is image up
    assert np.allclose(cam.position, [1, 2, 3]) and np.allclose(cam.to_world(cam.to_camera([[5.0, 6, 7]])), [5, 6, 7])
    back = Camera.from_dict(cam.to_dict())
    assert np.array_equal(back.K, cam.K) and np.array_equal(back.world_to_cam, cam.world_to_cam)
    with pytest.raises(ValueError):
        look_at([0, 0, 0], [0, 0, -1], [0, 0, 1])


@pytest.mark.parametrize("heading", ["x", "y"])
def test_auto_heading_follows_the_trajectory(heading: str) -> None:
    poses = toy_arrays(spacing=2.0, heading=heading)["poses"]
    h = heading_vectors(poses, "auto")
    assert np.allclose(h, [1, 0, 0] if heading == "x" else [0, 1, 0])
    # the trajectory moves along +x in the first case: the poses' y axis (nuScenes-like) would point sideways
    assert np.allclose(heading_vectors(poses, "y"), [0, 1, 0])


def test_families_geometry() -> None:
    poses = toy_arrays(spacing=2.0)["poses"]
    cfg = PlacementConfig(counts={f: 20 for f in FAMILIES})
    sensors = poses[:, :3, 3]
    for family, cams in ((f, sample_cameras(poses, f, 20, cfg, seed=1)) for f in FAMILIES):
        for c in cams:
            eye, forward = c.position, c.cam_to_world[:3, 2]
            near = sensors[np.argmin(np.linalg.norm(sensors[:, :2] - eye[:2], axis=1))]
            if family == "car":
                assert eye[2] == pytest.approx(cfg.car_height - SENSOR_HEIGHT, abs=1e-6)
                assert -np.sin(np.radians(12.01)) <= forward[2] <= -np.sin(np.radians(3.99))
                yaw = np.degrees(np.arctan2(forward[1], forward[0]))
                assert abs(yaw) <= 30.0 + 1e-6
                assert np.linalg.norm(eye[:2] - near[:2]) <= cfg.car_offset + 1e-6
            elif family == "conic":
                u, v, _ = c.project(sensors)
                assert np.isclose(np.abs(u - 512) + np.abs(v - 256), 0, atol=1e-6).any()  # looks at an apex
                assert cfg.conic_height[0] <= eye[2] <= cfg.conic_height[1]
            elif family == "top":
                assert np.allclose(forward, [0, 0, -1])
                assert 12.0 <= eye[2] <= 22.0
            else:
                assert np.allclose(forward, [0, 0, 1])
                assert -SENSOR_HEIGHT - 14.0 <= eye[2] <= -SENSOR_HEIGHT - 4.0


def test_same_seed_same_cameras_and_counts() -> None:
    poses = toy_arrays(spacing=2.0)["poses"]
    cfg = load_config(PlacementConfig, [{"width": 64, "height": 32, "counts": {f: 1 for f in FAMILIES}}])
    a = sample_views(poses, {"car": 3, "conic": 2, "top": 1, "bottom": 4}, cfg, seed=5, scene="s")
    b = sample_views(poses, {"car": 3, "conic": 2, "top": 1, "bottom": 4}, cfg, seed=5, scene="s")
    c = sample_views(poses, {"car": 3, "conic": 2, "top": 1, "bottom": 4}, cfg, seed=6, scene="s")
    assert [f for f, _ in a] == ["car"] * 3 + ["conic"] * 2 + ["top"] + ["bottom"] * 4
    assert all(np.array_equal(x.world_to_cam, y.world_to_cam) for (_, x), (_, y) in zip(a, b))
    assert not any(np.array_equal(x.world_to_cam, y.world_to_cam) for (_, x), (_, y) in zip(a, c))
    assert a[0][1].width == 64 and len(sample_views(poses, None, cfg)) == 4


def test_presets_and_bad_config() -> None:
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.pseudo_label import INFERENCE_PLACEMENT

    # the inference views are the fusion's: its presets count them, the fusion raises top/bottom to 15 m
    authors = load_config(FusionConfig, ["authors"], group="fusion")
    assert authors.counts == {"car": 400, "conic": 400, "top": 100, "bottom": 100}
    assert INFERENCE_PLACEMENT == {"top_altitude": 15.0, "bottom_altitude": 15.0}
    assert load_config(FusionConfig, ["paper"], group="fusion").counts["top"] == 250
    with pytest.raises(ConfigError, match="unknown camera families"):
        load_config(PlacementConfig, [{"counts": {"drone": 3}}])
    with pytest.raises(ConfigError, match="heading_axis"):
        load_config(PlacementConfig, [], ["heading_axis=z"])


def test_object_camera_looks_at_its_target_from_the_trajectory_side() -> None:
    poses = toy_arrays(spacing=2.0)["poses"]  # the sensor drives along +x at y = 0
    cfg = PlacementConfig()
    target = np.array([9.0, 6.0, -1.0])  # a thing beside the road, on the +y side
    sensors = poses[:, :3, 3]
    nearest = sensors[np.argmin(np.linalg.norm(sensors - target, axis=1))]
    toward = np.degrees(np.arctan2(nearest[1] - target[1], nearest[0] - target[0]))
    rng = np.random.default_rng(0)
    for _ in range(50):
        cam = object_camera(target, poses, cfg, rng)
        u, v, z = cam.project(target[None])
        assert (u[0], v[0]) == pytest.approx((cfg.width / 2, cfg.height / 2), abs=1e-6)  # dead centre
        eye = cam.position
        assert cfg.object_distance[0] - 1e-6 <= np.linalg.norm((eye - target)[:2]) <= cfg.object_distance[1] + 1e-6
        ground = -SENSOR_HEIGHT
        assert cfg.object_height[0] - 1e-6 <= eye[2] - ground <= cfg.object_height[1] + 1e-6
        side = np.degrees(np.arctan2(eye[1] - target[1], eye[0] - target[0]))  # the side of the nearest pose
        assert abs((side - toward + 180) % 360 - 180) <= cfg.object_yaw_deg + 1e-6 and -150 < side < -45
