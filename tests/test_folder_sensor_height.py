"""The target's measured sensor height places the virtual cameras (not SemanticKITTI's 1.73 m)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pc2d.fusion.config import FusionConfig
from pc2d.fusion.pseudo_label import inference_views
from pc2d.scenes.ground import sensor_height
from pc2d.views.placement import PlacementConfig


@dataclass
class FakeScene:
    meta: dict = field(default_factory=dict)
    name: str = "drive_000000_000009"
    poses: np.ndarray = field(default_factory=lambda: np.stack([np.eye(4)] * 10))


def car_heights(scene: FakeScene, **placement: float) -> np.ndarray:
    cfg = FusionConfig(counts={"car": 5}, placement=placement)
    return np.array([cam.position[2] for _, cam in inference_views(scene, cfg)])


def test_cameras_follow_the_measured_sensor_height() -> None:
    car = PlacementConfig().car_height
    np.testing.assert_allclose(car_heights(FakeScene()), car - 1.73)  # SemanticKITTI's default
    np.testing.assert_allclose(car_heights(FakeScene({"sensor_height": 2.6})), car - 2.6)
    np.testing.assert_allclose(car_heights(FakeScene({"sensor_height": 2.6}), sensor_height=1.0), car - 1.0)


def test_sensor_height_of_a_tilted_ground() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-20, 20, (20000, 2))
    ground = np.c_[xy, 0.05 * xy[:, 0] - 2.4 + rng.normal(0, 0.01, len(xy))]  # 5 % slope, 2.4 m below
    wall = np.c_[rng.uniform(-20, 20, 3000), np.full(3000, 8.0), rng.uniform(-2.4, 3, 3000)]
    assert abs(sensor_height(np.r_[ground, wall]) - 2.4 / np.sqrt(1 + 0.05**2)) < 0.02
    assert sensor_height(wall) is None  # no ground below the sensor
