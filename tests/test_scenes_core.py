"""Scene-preparation kernels on hand-made arrays: crop, registration, equalisation, KNN, normals, voxels."""

import numpy as np

from pc2d.scenes.chunks import extended_frames, scene_ranges, sequence_scenes
from pc2d.scenes.colour import CameraView, colourise, colourise_by_priority
from pc2d.scenes.geometry import crop_mask, relative_poses, transform, voxel_downsample
from pc2d.scenes.intensity import equalise, equalise_scans
from pc2d.scenes.normals import orient_toward, scene_normals
from pc2d.scenes.propagate import ANNOTATED, NONE, PROPAGATED, knn_majority, propagate_labels
from pc2d.sim.meshes import pose as rigid


def pose(yaw_deg: float, t: tuple[float, float, float]) -> np.ndarray:
    """Rotation of ``yaw_deg`` degrees about z, then translation ``t``."""
    return rigid(*t, yaw=np.deg2rad(yaw_deg))


def test_registration_puts_a_static_point_of_two_scans_at_one_place() -> None:
    world = np.array([[12.0, -3.0, 0.5]])
    poses = np.stack([pose(10, (100.0, 50.0, 1.0)), pose(35, (104.0, 52.0, 1.2))])
    local = [transform(world, np.linalg.inv(T)) for T in poses]  # the point as each scan saw it
    rel = relative_poses(poses)
    np.testing.assert_allclose(rel[0], np.eye(4), atol=1e-12)
    a, b = (transform(p, r) for p, r in zip(local, rel))
    np.testing.assert_allclose(a, b, atol=1e-5)
    np.testing.assert_allclose(a, local[0], atol=1e-5)  # the scene frame is the first scan's frame


def test_crop_removes_the_near_cube_and_outside_the_far_box() -> None:
    pts = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 2.5], [3.0, 0.0, 0.0], [5.0, 0.0, -2.6], [5.0, 0.0, -2.5]])
    box = [[-1000, 1000], [-1000, 1000], [-2.5, 1000]]
    assert crop_mask(pts, 2.0, box).tolist() == [False, True, True, False, True]
    assert crop_mask(pts, 0.0, box).tolist() == [True, True, True, False, True]


def test_equalisation_matches_the_hand_computed_case() -> None:
    # 256 bins over (0, 3): 0 -> bin 0, 1 -> bin 85, 2 -> bin 170, 3 -> bin 255; cdf 1,2,3,4 -> (cdf-1)*245/3.
    np.testing.assert_array_equal(equalise(np.array([0.0, 1.0, 2.0, 3.0])), [0, 81, 163, 245])
    # Scene pass over [0, 81, 163, 245] + [0, 245]: cdf 2,3,4,6 -> (cdf-2)*245/4 -> 0, 61, 122, 245; /255.
    a, b = equalise_scans([np.array([0.0, 1.0, 2.0, 3.0]), np.array([10.0, 20.0])], scene_pass=True)
    np.testing.assert_allclose(a, np.array([0, 61, 122, 245]) / 255, atol=1e-7)
    np.testing.assert_allclose(b, np.array([0, 245]) / 255, atol=1e-7)
    (c,) = equalise_scans([np.array([0.0, 1.0, 2.0, 3.0])], scene_pass=False)
    np.testing.assert_allclose(c, np.array([0, 81, 163, 245]) / 255, atol=1e-7)
    assert equalise(np.array([0.7, 0.7])).tolist() == [245.0, 245.0]  # constant: numpy widens the range by 0.5


def test_knn_majority_vote_on_a_toy_cloud() -> None:
    src = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [10, 0, 0], [10.2, 0, 0], [10, 0.2, 0]], np.float32)
    lab = np.array([5, 5, 7, 7, 7, 9])
    q = np.array([[0.05, 0.05, 0], [10.05, 0.05, 0]], np.float32)
    assert knn_majority(src, lab, q, k=3).tolist() == [5, 7]
    assert knn_majority(src, lab, q, k=3, chunk=1).tolist() == [5, 7]  # chunked queries: the same votes
    # k=2 tie: one vote each -> the nearest neighbour's label wins
    assert knn_majority(src, lab, np.array([[0.0, 0.19, 0]], np.float32), k=2).tolist() == [7]
    labels, source = propagate_labels(np.concatenate([src, q]), np.r_[lab, 0, 0].astype(np.int32),
                                      np.r_[[ANNOTATED] * 6, NONE, NONE].astype(np.uint8), k=3)
    assert labels.tolist() == [5, 5, 7, 7, 7, 9, 5, 7]
    assert source.tolist() == [1] * 6 + [PROPAGATED] * 2


def test_normals_point_toward_the_sensor() -> None:
    g = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2)
    plane = np.c_[g * 0.3, np.zeros(len(g))].astype(np.float32)
    pts = np.concatenate([plane, plane])
    origins = np.r_[np.tile([[1.0, 1.0, 2.0]], (100, 1)), np.tile([[1.0, 1.0, -2.0]], (100, 1))].astype(np.float32)
    for voxel in (0.0, 0.05):
        n = scene_normals(pts, origins, knn=8, radius=None, voxel=voxel)
        np.testing.assert_allclose(n[:100], np.tile([0, 0, 1.0], (100, 1)), atol=1e-5)
        np.testing.assert_allclose(n[100:], np.tile([0, 0, -1.0], (100, 1)), atol=1e-5)
    flipped = orient_toward(np.array([[0, 0, 1.0], [0, 0, 1.0]], np.float32), np.zeros((2, 3), np.float32),
                            np.array([[0, 0, 5.0], [0, 0, -5.0]], np.float32))
    assert flipped.tolist() == [[0, 0, 1], [0, 0, -1]]


def test_voxel_downsample_maps_every_point_to_its_representative() -> None:
    pts = np.array([[0.1, 0.1, 0.1], [0.9, 0.2, 0.3], [1.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [1.2, 0.9, 0.1]])
    rep, inv = voxel_downsample(pts, 1.0)
    assert rep.tolist() == [3, 0, 2]  # voxels (-1,0,0), (0,0,0), (1,0,0), each by its first point
    assert inv.tolist() == [1, 1, 2, 0, 2]
    values = np.array([10, 20, 30])  # computed on the representatives
    assert values[inv].tolist() == [20, 20, 30, 10, 30]
    rep0, inv0 = voxel_downsample(pts, 0.0)
    assert rep0.tolist() == inv0.tolist() == [0, 1, 2, 3, 4]


def test_scenes_of_a_sequence_and_their_extension() -> None:
    assert scene_ranges(130, 60) == [(0, 59), (60, 129)]  # 10 left (< 30): merged into the previous scene
    assert scene_ranges(150, 60) == [(0, 59), (60, 119), (120, 149)]  # 30 left (>= 30): own scene
    assert scene_ranges(20, 60) == [(0, 19)]
    assert extended_frames(60, 119, 200, 20, 2) == (tuple(range(40, 60, 2)) + tuple(range(60, 120))
                                                     + tuple(range(121, 140, 2)))
    assert extended_frames(0, 3, 5, 4, 2) == (0, 1, 2, 3)  # clipped at the sequence ends
    s = sequence_scenes("08", 12, 6, extension=2, step=1)[1]
    assert (s.name, s.frames[:3], s.extension[:3]) == ("08_000006_000011", (4, 5, 6), (True, True, False))


def test_colourise_takes_the_pixel_of_visible_points_only() -> None:
    img = np.arange(4 * 4 * 3, dtype=np.uint8).reshape(4, 4, 3)
    K = np.array([[2.0, 0, 2, 0], [0, 2.0, 2, 0], [0, 0, 1, 0]])  # 4x4 pixels, principal point at (2, 2)
    pts = np.array([[0, 0, 2.0], [0, 0, 5.0], [0.5, 0.5, 2.0], [50, 0, 2.0]], np.float32)  # 2nd hides behind 1st
    rgb = colourise(pts, np.array([0.0, 1.0, 0.5, 0.2]), [CameraView(img, np.eye(4), K)], point_size=1)
    assert rgb.tolist() == [img[2, 2].tolist(), [255] * 3, img[2, 2].tolist(), [51] * 3]
    far = colourise(pts[1:2], np.array([1.0]), [CameraView(img, np.eye(4), K)], max_depth=4.0)
    assert far.tolist() == [[255] * 3]


def test_colourise_by_priority_keeps_the_first_camera_that_sees_a_point() -> None:
    K = np.array([[2.0, 0, 2, 0], [0, 2.0, 2, 0], [0, 0, 1, 0]])  # 4x4 pixels: sees x / z in [-1, 1)
    beside = np.eye(4)
    beside[0, 3] = 1.5  # a second camera whose field is shifted: sees x in [-3.5, 0.5) at z = 2
    front, left = (CameraView(np.full((4, 4, 3), c, np.uint8), m, K) for c, m in ((10, np.eye(4)), (200, beside)))
    # both cameras see the first point, only the second the second, only the first the third, none the last
    pts = np.array([[0, 0, 2.0], [-2.5, 0, 2.0], [1.5, 0, 2.0], [10, 0, 2.0]], np.float32)
    grey = np.array([0.0, 0.0, 0.0, 0.2])
    rgb = colourise_by_priority(pts, grey, [[front], [left]], point_size=1)
    assert rgb[:, 0].tolist() == [10, 200, 10, 51]
    assert colourise_by_priority(pts, grey, [[left], [front]], point_size=1)[:, 0].tolist() == [200, 200, 10, 51]
