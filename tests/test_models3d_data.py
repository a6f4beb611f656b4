"""Voxelisation with point <-> voxel maps, features, intensity normalisation, augmentation, batching."""

import numpy as np
import pytest

from pc2d.models3d.augment import augment, augment_matrix
from pc2d.models3d.config import AugmentConfig
from pc2d.models3d.voxelize import (collate, make_sample, normalise_intensity, point_features, voxel_majority,
                                    voxel_mean, voxelize)


def test_voxelize_maps_every_point_to_its_voxel_in_order() -> None:
    xyz = np.array([[0.01, 0.01, 0.01], [1.02, 0.0, 0.0], [0.04, 0.03, 0.02], [-0.5, 0.0, 0.0], [1.04, 0.01, 0.0]])
    coords, inverse = voxelize(xyz, 0.05)
    # grid before the shift: (0,0,0) (20,0,0) (0,0,0) (-10,0,0) (20,0,0); shifted by -(-10)
    assert coords.tolist() == [[0, 0, 0], [10, 0, 0], [30, 0, 0]]
    assert inverse.tolist() == [1, 2, 1, 0, 2]
    assert coords.dtype == np.int32 and inverse.dtype == np.int64


def test_voxel_mean_and_majority() -> None:
    inverse = np.array([0, 0, 1, 1, 1, 2])
    values = np.array([[1.0], [3.0], [2.0], [4.0], [6.0], [5.0]])
    assert voxel_mean(values, inverse, 3)[:, 0].tolist() == [2.0, 4.0, 5.0]
    labels = np.array([3, 0, 2, 2, 1, 0])  # voxel 0: one labelled 3; voxel 1: 2 wins; voxel 2: only ignore
    assert voxel_majority(labels, inverse, 3, 4).tolist() == [3, 2, 0]


def test_sample_round_trip_gives_one_value_per_original_point() -> None:
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-5, 5, (500, 3)).astype(np.float32)
    xyz[250:] = xyz[:250] + 0.001  # duplicates share voxels
    labels = rng.integers(1, 5, 500)
    s = make_sample(xyz, rng.random(500).astype(np.float32), labels, 0.2, "intensity_xyz", 5)
    assert s["feats"].shape == (len(s["coords"]), 5)
    assert s["inverse"].shape == (500,)
    voxel_pred = np.arange(len(s["coords"])) * 7  # any per-voxel value
    per_point = voxel_pred[s["inverse"]]
    assert per_point.shape == (500,)
    # every point gets the value of the voxel that contains it
    grid = np.floor(xyz / 0.2).astype(np.int64)
    grid -= grid.min(0)
    assert np.array_equal(s["coords"][s["inverse"]], grid)


def test_point_features_sets() -> None:
    xyz = np.array([[10.0, -20.0, 5.0]], dtype=np.float32)
    i = np.array([0.25], dtype=np.float32)
    assert point_features(xyz, i, "intensity").tolist() == [[0.25, 1.0]]
    assert point_features(xyz, i, "intensity_xyz").tolist() == [[0.25, 1.0, 1.0, -2.0, 0.5]]
    assert point_features(xyz, i, "constant").tolist() == [[1.0]]


def test_intensity_normalisation_is_scale_free() -> None:
    rng = np.random.default_rng(1)
    remission = rng.random(1000) ** 2  # SemanticKITTI-like 0..1
    nuscenes_like = remission * 255.0  # same returns on the 0..255 scale
    for method in ("equalise", "max"):
        a, b = normalise_intensity(remission, method), normalise_intensity(nuscenes_like, method)
        np.testing.assert_allclose(a, b, atol=1e-6)
        assert a.min() >= 0 and a.max() <= 1
    eq = normalise_intensity(remission, "equalise")
    assert eq.max() == pytest.approx(245 / 255)
    assert abs(np.median(eq) - 0.5 * 245 / 255) < 0.05  # equalised: median in the middle of the range


def test_augmentation_is_a_rigid_flip_rotation_scale_translation() -> None:
    cfg = AugmentConfig()
    rng = np.random.default_rng(3)
    m = augment_matrix(cfg, rng)
    lin = m[:3, :3]
    s = np.cbrt(abs(np.linalg.det(lin)))
    assert cfg.scale[0] <= s <= cfg.scale[1]
    np.testing.assert_allclose(lin.T @ lin, s**2 * np.eye(3), atol=1e-9)  # similarity transform
    assert lin[2, 2] == pytest.approx(s)  # z axis kept (rotation about z, flips of x/y only)
    xyz = np.random.default_rng(4).normal(size=(100, 3))
    out = augment(xyz, cfg, np.random.default_rng(3))
    np.testing.assert_allclose(out, xyz @ lin.T + m[:3, 3], atol=1e-5)
    off = augment(xyz, AugmentConfig(flip=False, rotate_deg=0, scale=[1, 1], translate_std=0), rng)
    np.testing.assert_allclose(off, xyz, atol=1e-6)


def test_collate_adds_batch_column_and_offsets() -> None:
    a = {"coords": np.zeros((2, 3), np.int32), "feats": np.ones((2, 1), np.float32), "inverse": np.array([0, 1, 1]),
         "labels": np.array([1, 2])}
    b = {"coords": np.ones((3, 3), np.int32), "feats": np.zeros((3, 1), np.float32), "inverse": np.array([2, 0]),
         "labels": np.array([3, 0, 1])}
    batch = collate([a, b])
    assert batch["coords"][:, 0].tolist() == [0, 0, 1, 1, 1]
    assert batch["offset"].tolist() == [2, 5]
    assert batch["labels"].tolist() == [1, 2, 3, 0, 1]
    assert batch["batch_size"] == 2 and len(batch["inverse"]) == 2
