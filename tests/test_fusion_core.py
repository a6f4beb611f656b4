"""Back-projection, depth-map hole filling, the surfel mesh and voting on hand-made data (exact values)."""

import numpy as np
import pytest
import torch

from pc2d.fusion.backproject import fill_depth_holes, in_view, occlusion_test
from pc2d.fusion.mesh import MeshDepth, surfel_mesh, voxel_means
from pc2d.fusion.voting import Accumulator, finalize, normalised, smooth_scores

# f = 10 px, principal point (4, 2): an 8 x 4 image; the camera sits at the origin looking along +z.
K = torch.tensor([[10.0, 0.0, 4.0], [0.0, 10.0, 2.0], [0.0, 0.0, 1.0]])
W2C = torch.eye(4)
P = K @ W2C[:3]


def visible_points(points, projection, width, height, depth_map, near, far, delta, ranges=None):
    """in_view, then the occlusion test against ``depth_map`` when one is given (as the fusion runs them)."""
    idx, pix, z = in_view(points, projection, width, height, near, far, ranges)
    return (idx, pix) if depth_map is None else occlusion_test(idx, pix, z, depth_map, delta)


def test_points_land_on_their_pixel_and_the_depth_range_crops() -> None:
    pts = torch.tensor([
        [0.0, 0.0, 5.0],     # u = 4, v = 2 -> pixel (2, 4)
        [0.15, -0.1, 2.0],   # u = 4.75, v = 1.5 -> (1, 4)
        [0.0, 0.0, 0.5],     # nearer than 1 m: cropped
        [0.0, 0.0, 31.0],    # beyond 30 m: cropped
        [3.0, 0.0, 5.0],     # u = 10: outside the image
        [-0.39, -0.19, 1.0],  # u = 0.1, v = 0.1 -> (0, 0)
    ])
    idx, pix = visible_points(pts, P, 8, 4, None, near=1.0, far=30.0, delta=0.5)
    assert idx.tolist() == [0, 1, 5]
    assert pix.tolist() == [2 * 8 + 4, 1 * 8 + 4, 0]


def test_every_point_falls_in_the_pixel_it_is_drawn_in() -> None:
    from pc2d.render.zbuffer import render
    from pc2d.views.camera import Camera

    g = torch.Generator().manual_seed(0)
    pts = torch.stack([torch.rand(3000, generator=g) * 2.4 - 1.2, torch.rand(3000, generator=g) * 1.2 - 0.6,
                       torch.rand(3000, generator=g) * 3 + 0.5], 1)  # across the image borders and near plane
    r = render(pts, Camera(K.numpy(), W2C.numpy(), 8, 4), point_size=1, near=1.0, far=30.0)
    idx, pix, z = in_view(pts, P, 8, 4, near=1.0, far=30.0)
    drawn = r.index.reshape(-1)
    assert 0 < len(idx) < len(pts) and torch.isin(drawn[drawn >= 0], idx).all()
    winners = drawn[pix] == idx  # the z-buffer winner of a point's pixel is drawn there: in_view agrees
    assert torch.equal(torch.sort(drawn[drawn >= 0]).values, idx[winners])
    assert torch.equal(r.depth.reshape(-1)[pix[winners]], z[winners])


def test_occlusion_test_keeps_points_within_delta_of_the_depth_map() -> None:
    pts = torch.tensor([[0.0, 0.0, 5.0], [0.0, 0.0, 5.4], [0.0, 0.0, 5.6], [0.0, 0.0, 9.0]])
    depth = torch.full((4, 8), float("inf"))
    depth[2, 4] = 5.0
    idx, _ = visible_points(pts, P, 8, 4, depth, near=1.0, far=30.0, delta=0.5)
    assert idx.tolist() == [0, 1]
    idx, _ = visible_points(pts, P, 8, 4, None, near=1.0, far=30.0, delta=0.5)
    assert idx.tolist() == [0, 1, 2, 3]


def test_depth_closing_fills_holes_and_keeps_slopes_and_silhouettes() -> None:
    inf = float("inf")
    wall = torch.full((5, 5), 5.0)
    wall[2, 2] = 20.0  # a far point seen through a gap of the wall
    assert fill_depth_holes(wall, 3)[2, 2].item() == 5.0
    slope = torch.arange(25, dtype=torch.float32).view(5, 5)  # a grazing road: depth grows along the image
    assert torch.equal(fill_depth_holes(slope, 3), slope)
    obj = torch.full((5, 7), inf)
    obj[1:4, 1:4] = 3.0  # an object against the empty sky keeps its outline
    assert torch.equal(fill_depth_holes(obj, 3), obj)
    assert torch.equal(fill_depth_holes(wall, 1), wall)


def test_surfel_mesh_depth_of_a_plane() -> None:
    xs, ys = np.meshgrid(np.arange(-3, 3, 0.05), np.arange(-3, 3, 0.05))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 4.0)], 1).astype(np.float32)
    normals = np.tile([[0.0, 0.0, -1.0]], (len(pts), 1)).astype(np.float32)
    centres, n = voxel_means(pts, normals, 0.1)
    assert len(centres) == 60 * 60
    np.testing.assert_allclose(n, normals[: len(n)], atol=1e-6)
    verts, tris = surfel_mesh(centres, n, 0.1)
    assert verts.shape == (4 * 3600, 3) and tris.shape == (2 * 3600, 3)
    depth = MeshDepth(verts, tris).depth(K.double(), W2C.double(), 8, 4)
    np.testing.assert_allclose(depth.numpy(), 4.0, atol=1e-5)


def test_mesh_depth_within_reach_casts_only_where_a_point_may_be_hidden_and_keeps_the_same_points() -> None:
    xs, ys = np.meshgrid(np.arange(-3, 3, 0.05), np.arange(0, 3, 0.05))  # a plane covering the lower rows only
    pts = np.stack([xs.ravel(), ys.ravel(), 4.0 + xs.ravel()], 1).astype(np.float32)
    normals = np.tile([[0.7071, 0.0, -0.7071]], (len(pts), 1)).astype(np.float32)
    mesh = MeshDepth(*surfel_mesh(*voxel_means(pts, normals, 0.1), 0.1))
    full = mesh.depth(K.double(), W2C.double(), 8, 4).reshape(-1)
    d27, d28 = float(full[27]), float(full[28])
    # pixel 27: in front of the surface, just behind it (within delta) and hidden; 28: in front only; 3: no surface
    pix = torch.tensor([27, 27, 27, 28, 3])
    z = torch.tensor([d27 - 1.0, d27 + 0.3, d27 + 2.0, d28 - 1.0, 9.0])
    idx = torch.arange(5)
    part = mesh.depth(K.double(), W2C.double(), 8, 4, pix, z - 0.5).reshape(-1)
    assert part[27] == full[27]
    assert torch.isinf(part[28]) and torch.isinf(part[3]) and torch.isinf(part[[0, 1, 2, 29, 31]]).all()
    kept = occlusion_test(idx, pix, z, part.view(4, 8), 0.5)
    assert kept[0].tolist() == occlusion_test(idx, pix, z, full.view(4, 8), 0.5)[0].tolist() == [0, 1, 3, 4]
    # a reach at or behind the camera: every surface is beyond it, nothing is cast
    assert torch.isinf(mesh.depth(K.double(), W2C.double(), 8, 4, pix, torch.full((5,), -0.5))).all()


def test_in_view_on_ranges_reads_only_those_slices_and_keeps_scene_positions() -> None:
    pts = torch.tensor([[0.0, 0.0, 5.0], [0.0, 0.0, 0.5], [0.15, -0.1, 2.0], [0.0, 0.0, 5.4], [0.0, 0.0, 5.6]])
    idx, pix, z = in_view(pts, P, 8, 4, near=1.0, far=30.0)
    assert idx.tolist() == [0, 2, 3, 4] and pix.tolist() == [20, 12, 20, 20]
    assert z.tolist() == pytest.approx([5.0, 2.0, 5.4, 5.6])
    idx, pix, z = in_view(pts, P, 8, 4, 1.0, 30.0, ranges=torch.tensor([[1, 3], [4, 5]]))
    assert idx.tolist() == [2, 4] and pix.tolist() == [12, 20]
    depth = torch.full((4, 8), float("inf"))
    depth[2, 4], depth[1, 4] = 5.0, 1.0
    assert [t.tolist() for t in occlusion_test(idx, pix, z, depth, 0.5)] == [[], []]
    idx, pix = visible_points(pts, P, 8, 4, depth, 1.0, 30.0, 0.5, ranges=torch.tensor([[0, 5]]))
    assert idx.tolist() == [0, 3] and pix.tolist() == [20, 20]


def test_mesh_depth_cast_through_some_pixels_equals_the_full_map_there() -> None:
    xs, ys = np.meshgrid(np.arange(-3, 3, 0.05), np.arange(0, 3, 0.05))  # a plane covering the lower rows only
    pts = np.stack([xs.ravel(), ys.ravel(), 4.0 + xs.ravel()], 1).astype(np.float32)
    normals = np.tile([[0.7071, 0.0, -0.7071]], (len(pts), 1)).astype(np.float32)
    mesh = MeshDepth(*surfel_mesh(*voxel_means(pts, normals, 0.1), 0.1))
    full = mesh.depth(K.double(), W2C.double(), 8, 4)
    pixels = torch.tensor([3, 27, 27, 30, 0])
    part = mesh.depth(K.double(), W2C.double(), 8, 4, pixels, torch.full((5,), 1e3))  # every surface within reach
    cast = torch.zeros(32, dtype=torch.bool)
    cast[pixels] = True
    assert torch.isfinite(full.reshape(-1)[27]) and torch.isinf(full.reshape(-1)[3])
    assert torch.equal(part.reshape(-1)[cast], full.reshape(-1)[cast])
    assert torch.isinf(part.reshape(-1)[~cast]).all()


def test_accumulator_rows_move_to_scene_order() -> None:
    acc = _acc_with([([0, 2], [[0.1, 0.9], [0.8, 0.2]])], n=3, c=2)
    acc.scatter_rows(torch.tensor([2, 0, 1]))  # row i -> row order[i]
    assert acc.scores.tolist() == [pytest.approx([0.0, 0.0]), pytest.approx([0.8, 0.2]), pytest.approx([0.1, 0.9])]
    assert acc.votes.view(3, 2).tolist() == [[0, 0], [1, 0], [0, 1]]
    assert acc.seen.tolist() == [0, 1, 1]


def _acc_with(view_scores: list[tuple[list[int], list[list[float]]]], n: int, c: int) -> Accumulator:
    acc = Accumulator(n, c, "cpu")
    for points, scores in view_scores:
        s = torch.tensor(scores)
        pix = torch.arange(len(points))
        acc.add(torch.tensor(points), pix, s, [s.argmax(1)])
    return acc


def test_voting_sums_scores_counts_votes_and_leaves_unseen_points_ignored() -> None:
    acc = _acc_with([([0, 1], [[0.1, 0.6, 0.3], [0.2, 0.2, 0.6]]),
                     ([0], [[0.1, 0.4, 0.5]]),
                     ([0], [[0.1, 0.45, 0.45]])], n=3, c=3)
    r = finalize(acc, np.zeros((3, 3), np.float32))
    np.testing.assert_allclose(r.scores, [[0.3, 1.45, 1.25], [0.2, 0.2, 0.6], [0, 0, 0]], atol=1e-6)
    assert r.votes.tolist() == [[0, 2, 1], [0, 0, 1], [0, 0, 0]]
    assert r.seen.tolist() == [3, 1, 0]
    assert r.label.tolist() == [1, 2, 0]
    np.testing.assert_allclose(r.confidence, [1.45 / 3, 0.6, 0.0], atol=1e-6)


def test_background_lead_ranks_a_point_below_an_equally_shared_one_that_class_0_does_not_contest() -> None:
    # both points give class 1 a 0.5 share; the first gives the rest to class 0 (a building?), the second to 2
    acc = _acc_with([([0, 1, 2], [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.6, 0.3, 0.1]])], n=4, c=3)
    share = finalize(acc, np.zeros((4, 3), np.float32))
    lead = finalize(acc, np.zeros((4, 3), np.float32), confidence="background_lead")
    assert lead.label.tolist() == share.label.tolist()
    np.testing.assert_allclose(share.confidence, [0.5, 0.5, 0.6, 0.0], atol=1e-6)
    np.testing.assert_allclose(lead.confidence, [0.0, 0.5, 0.0, 0.0], atol=1e-6)  # class 0 wins point 2


def test_label_from_votes_differs_from_summed_scores() -> None:
    # two lukewarm votes for class 1 against one confident view for class 2
    acc = _acc_with([([0], [[0.0, 0.5, 0.4]]), ([0], [[0.0, 0.5, 0.4]]), ([0], [[0.0, 0.0, 1.0]])], n=1, c=3)
    assert finalize(acc, np.zeros((1, 3), np.float32), "scores").label.tolist() == [2]
    assert finalize(acc, np.zeros((1, 3), np.float32), "votes").label.tolist() == [1]


def test_unseen_points_are_filled_from_their_nearest_seen_neighbours_by_option() -> None:
    pts = np.array([[0, 0, 0], [10, 0, 0], [0.1, 0, 0], [9.9, 0, 0]], np.float32)
    acc = _acc_with([([0, 1], [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])], n=4, c=3)
    assert finalize(acc, pts).label.tolist() == [1, 2, 0, 0]
    filled = finalize(acc, pts, fill_unseen_k=1)
    assert filled.label.tolist() == [1, 2, 1, 2]
    assert filled.seen.tolist() == [1, 1, 0, 0]


def test_knn_smoothing_outvotes_an_isolated_mistake_within_the_radius() -> None:
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0], [5, 0, 0]], np.float32)
    scores = torch.tensor([[0, 1.0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 1.0, 0], [0, 0, 1.0]])
    seen = torch.ones(5, dtype=torch.int32)
    out = smooth_scores(pts, normalised(scores), seen, k=3, radius=0.5, self_weight=1.0)
    assert out.argmax(1).tolist() == [1, 1, 1, 1, 2]  # the far point has no neighbour within 0.5 m
    np.testing.assert_allclose(out.sum(1).numpy(), 1.0, atol=1e-6)
    np.testing.assert_allclose(out[2].numpy(), [0, 0.75, 0.25], atol=1e-6)  # itself + 3 neighbours


@pytest.mark.parametrize("bad", [{"occlusion": "nksr"}, {"label_from": "logits"}, {"amp": "fp8"},
                                 {"confidence": "margin"}])
def test_config_rejects_bad_values(bad: dict) -> None:
    from pc2d.errors import ConfigError
    from pc2d.fusion.config import FusionConfig

    with pytest.raises(ConfigError, match=next(iter(bad))):
        FusionConfig(**bad)
