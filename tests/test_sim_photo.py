"""The simulated cameras' photo look (pc2d.sim.photo): exact values on small inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pc2d.errors import ConfigError
from pc2d.sim.config import AppearanceConfig, load_sim_config
from pc2d.sim.photo import finish, surface_texture, value_noise


def test_the_default_look_changes_nothing() -> None:
    colour = np.random.default_rng(0).uniform(0, 255, (4, 6, 3))
    assert np.array_equal(finish(colour, AppearanceConfig(), np.random.default_rng(1)), colour)
    assert np.array_equal(surface_texture(colour.reshape(-1, 3), AppearanceConfig()), np.ones(24))


def test_vignetting_darkens_the_corners_by_its_share() -> None:
    out = finish(np.full((3, 5, 3), 100.0), AppearanceConfig(vignetting=0.3), np.random.default_rng(0))
    assert out[1, 2, 0] == pytest.approx(100.0)  # the centre
    r2 = (2 / 2.5) ** 2 + (1 / 1.5) ** 2  # corner (0, 0) of a 5 x 3 image, radii normalised to the half sizes
    assert out[0, 0] == pytest.approx(100.0 * (1 - 0.3 * r2 / 2))


def test_exposure_and_white_balance_are_one_gain_per_frame_and_channel() -> None:
    colour = np.random.default_rng(0).uniform(10, 200, (4, 6, 3))
    look = AppearanceConfig(exposure=0.5, white_balance=0.1)
    a, b = (finish(colour, look, np.random.default_rng(s)) / colour for s in (1, 2))
    for ratio in (a, b):
        assert np.allclose(ratio, ratio[0, 0])  # the same gain everywhere in the frame
    assert not np.allclose(a[0, 0], b[0, 0])  # two frames, two exposures
    assert not np.allclose(a[0, 0, 0], a[0, 0, 1])  # channels differ (white balance)


def test_texture_is_fixed_to_the_world_surface() -> None:
    points = np.random.default_rng(0).uniform(-20, 20, (5000, 3))
    look = AppearanceConfig(texture=0.3, texture_scale=0.15)
    t = surface_texture(points, look)
    assert np.array_equal(t, surface_texture(points.copy(), look))  # any frame, any camera: the same value
    assert t.min() >= 0.7 and t.max() <= 1.3 and t.std() > 0.05
    near = surface_texture(points + 1e-4, look)
    assert np.abs(near - t).max() < 0.01  # smooth: 0.1 mm moves it by little
    noise = value_noise(points, 0.15)
    assert noise.min() >= -1 and noise.max() <= 1 and abs(noise.mean()) < 0.05


def test_the_cameras_of_the_real_domains_look_like_photos() -> None:
    for fmt in ("semantickitti", "nuscenes"):
        look = load_sim_config(fmt, "demo").camera.appearance
        assert look.texture > 0 and look.exposure > 0 and look.blur > 0


def test_an_impossible_look_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="camera.appearance"):
        load_sim_config("semantickitti", "tiny", ["camera.appearance.vignetting=1.5"])
