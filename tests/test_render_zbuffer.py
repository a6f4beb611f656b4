"""The z-buffer renderer: exact pixels, nearest point wins, point-size footprints, depth range, hole filling."""

import numpy as np
import pytest
import torch

from pc2d.render import zbuffer
from pc2d.render.zbuffer import chunk_bounds, homogeneous, pixel_test, project, render
from pc2d.views.camera import Camera, look_at, pinhole

W, H = 16, 8


def camera(width: int = W, height: int = H) -> Camera:
    """Camera at the origin looking along +x (world z up): a world point (x, y, z) lands at
    u = W/2 - f y / x, v = H/2 - f z / x with f = W/2 (90 deg horizontal FOV)."""
    return Camera(pinhole(width, height, 90.0), look_at([0, 0, 0], [1, 0, 0], [0, 0, 1]), width, height)


def pts(*rows: tuple[float, float, float]) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float32)


def test_point_lands_on_its_computed_pixel() -> None:
    # f = 8: u = 8 + 8 * 3 / 10 = 10.4, v = 4 - 8 * 0.6 / 10 = 3.52 -> pixel (x 10, y 3)
    p = pts((10.0, -3.0, 0.6))
    u, v, z = project(p, camera())
    assert u.item() == pytest.approx(10.4) and v.item() == pytest.approx(3.52) and z.item() == pytest.approx(10.0)
    r = render(p, camera(), point_size=1)
    assert r.index.shape == (H, W) and r.depth.shape == (H, W)
    assert r.index.dtype == torch.int64 and r.depth.dtype == torch.float32
    assert torch.nonzero(r.index >= 0).tolist() == [[3, 10]]
    assert r.index[3, 10].item() == 0 and r.depth[3, 10].item() == pytest.approx(10.0)
    assert torch.isinf(r.depth).sum().item() == W * H - 1 and (r.index == -1).sum().item() == W * H - 1


def test_nearer_of_two_points_on_one_ray_wins_in_any_order() -> None:
    far, near = (20.0, -6.0, 1.2), (10.0, -3.0, 0.6)  # same ray through pixel (10, 3)
    for order, winner in (((far, near), 1), ((near, far), 0)):
        r = render(pts(*order), camera(), point_size=1)
        assert r.index[3, 10].item() == winner
        assert r.depth[3, 10].item() == pytest.approx(10.0)
        assert (r.index >= 0).sum().item() == 1


def test_depth_is_exact_float32() -> None:
    d = np.float32(7.123456)
    r = render(pts((float(d), 0.1, 0.1)), camera(), point_size=1)
    assert r.depth[r.index >= 0].item() == float(d)


@pytest.mark.parametrize("k, rows, cols", [
    (1, [3], [10]),
    (2, [3, 4], [10, 11]),
    (3, [2, 3, 4], [9, 10, 11]),
])
def test_footprint_of_point_size_k(k: int, rows: list[int], cols: list[int]) -> None:
    # u = 10.6, v = 3.68: size k covers x from floor(u - (k-1)/2) (k=2: 10, k=3: 9), k pixels wide; same for y
    p = pts((10.0, -3.25, 0.4))
    u, v, _ = project(p, camera())
    assert (u.item(), v.item()) == pytest.approx((10.6, 3.68))
    r = render(p, camera(), point_size=k)
    got = torch.nonzero(r.index == 0)
    assert sorted(set(got[:, 0].tolist())) == rows and sorted(set(got[:, 1].tolist())) == cols
    assert len(got) == k * k and (r.index >= 0).sum().item() == k * k


def test_footprint_partly_outside_the_image_keeps_the_inside() -> None:
    # u = 0.2, v = 0.2 with size 3 covers x, y in {-1, 0, 1}: four pixels inside
    p = pts((8.0, 7.8, 3.8))
    r = render(p, camera(), point_size=3)
    assert torch.nonzero(r.index == 0).tolist() == [[0, 0], [0, 1], [1, 0], [1, 1]]


def test_large_footprint_nearer_point_wins_overlap() -> None:
    a, b = (10.0, -3.0, 0.6), (5.0, -1.6, 0.3)  # b nearer, u = 10.56, v = 3.52
    r = render(pts(a, b), camera(), point_size=3)
    assert r.index[3, 10].item() == 1 and r.depth[3, 10].item() == pytest.approx(5.0)


def test_depth_range_and_points_behind_are_culled() -> None:
    p = pts((0.05, 0.0, 0.0), (-5.0, 0.0, 0.0), (150.0, 0.0, 0.0), (50.0, 0.0, 0.0))
    r = render(p, camera(), point_size=1, near=0.1, far=100.0)
    assert sorted(r.index[r.index >= 0].tolist()) == [3]


@pytest.mark.parametrize("chunk", [1 << 20, 999])
def test_many_points_match_a_reference_zbuffer(chunk: int, monkeypatch) -> None:
    monkeypatch.setattr(zbuffer, "CHUNK", chunk)  # several chunks must give the same image as one
    g = torch.Generator().manual_seed(0)
    n = 5000
    p = torch.stack([torch.rand(n, generator=g) * 30 + 1, torch.randn(n, generator=g) * 5,
                     torch.randn(n, generator=g) * 2], 1)
    cam = camera(64, 32)
    r = render(p, cam, point_size=1)
    u, v, z = (t.numpy() for t in project(p, cam))
    ref = np.full((32, 64), np.inf)
    idx = np.full((32, 64), -1)
    for i in np.argsort(-z, kind="stable"):  # painter's algorithm: nearest written last
        x, y = int(np.floor(u[i])), int(np.floor(v[i]))
        if 0 <= x < 64 and 0 <= y < 32 and 0.1 <= z[i] <= 100:
            ref[y, x], idx[y, x] = z[i], i
    assert np.array_equal(r.index.numpy(), idx)
    assert np.array_equal(r.depth.numpy(), ref.astype(np.float32))


def test_pixel_test_floors_and_reads_every_bound_from_a_sign_bit() -> None:
    # homogeneous (u z, v z, z) rows; a 4 x 2 image, depth range [1, 10]
    u = torch.tensor([0.0, 3.999, 4.0, -1e-4, 2.5, 2.5, 2.5, 2.5, 2.5, -2.5])
    v = torch.tensor([0.0, 1.999, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 1.0, -1.0])
    z = torch.tensor([1.0, 10.0, 5.0, 5.0, 5.0, 0.999, 10.001, -3.0, 0.0, -2.0])
    col, row, out = pixel_test(torch.stack([u * z, v * z, z]), 0.0, 4, 2, 1.0, 10.0)
    assert col[:3].tolist() == [0, 3, 4] and row[:3].tolist() == [0, 1, 1] and col.dtype == torch.int32
    # in: both depth bounds inclusive; out: u = 4 (= width), u < 0, v = 2, too near, too far, behind the camera
    # (also where u z / z would be in the image), on the camera plane
    assert (out >= 0).tolist() == [True, True] + [False] * 8
    col, row, out = pixel_test(torch.stack([u * z, v * z, z]), 0.5, 5, 3, 1.0, 10.0)  # a size-2 canvas
    assert col[:4].tolist() == [0, 4, 4, 0] and (out[:4] >= 0).all()


def test_chunks_cover_the_ranges_in_order() -> None:
    assert chunk_bounds(10, size=4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_bounds(100, torch.tensor([[2, 9], [20, 21], [30, 30]]), size=4) == [(2, 6), (6, 9), (20, 21)]


@pytest.mark.parametrize("k", [1, 2])
def test_render_of_ranges_equals_the_render_of_those_points(k: int, monkeypatch) -> None:
    monkeypatch.setattr(zbuffer, "CHUNK", 700)
    g = torch.Generator().manual_seed(1)
    n = 4000
    # some points behind the camera, nearer than near or outside the image: ranges keep them uncompacted
    p = torch.stack([torch.rand(n, generator=g) * 40 - 9, torch.randn(n, generator=g) * 5,
                     torch.randn(n, generator=g) * 2], 1)
    p[::97] = 0.0
    ranges = torch.tensor([[0, 1000], [1500, 1501], [2600, 4000]])
    keep = torch.cat([torch.arange(a, b) for a, b in ranges.tolist()])
    part = render(p, camera(64, 32), point_size=k, ranges=ranges)
    ref = render(p[keep], camera(64, 32), point_size=k)
    assert torch.equal(part.index, torch.where(ref.index >= 0, keep[ref.index.clamp(min=0)], ref.index))
    assert torch.equal(part.depth, ref.depth)
    assert (part.index >= 0).any() and not torch.isin(part.index, torch.arange(1000, 1500)).any()


@pytest.mark.parametrize("k", [1, 2])
def test_reordered_render_with_ids_equals_the_original_even_on_depth_ties(k: int, monkeypatch) -> None:
    monkeypatch.setattr(zbuffer, "CHUNK", 300)
    g = torch.Generator().manual_seed(2)
    n = 2000  # on the plane x = 10: every point has depth 10, ~8 points per pixel tie
    p = torch.stack([torch.full((n,), 10.0), torch.rand(n, generator=g) * 20 - 10,
                     torch.rand(n, generator=g) * 10 - 5], 1)
    ref = render(p, camera(), point_size=k)
    perm = torch.randperm(n, generator=g)
    plain = render(p[perm], camera(), point_size=k)
    assert not torch.equal(perm[plain.index.clamp(min=0)], ref.index.clamp(min=0))  # ties went the other way
    for ranges in (None, torch.tensor([[0, n]])):
        r = render(p[perm], camera(), point_size=k, ranges=ranges, ids=perm)
        assert torch.equal(r.index, ref.index) and torch.equal(r.depth, ref.depth)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError):
        render(pts((1.0, 0.0, 0.0)), camera(), point_size=0)
    with pytest.raises(ValueError):
        render(pts((1.0, 0.0, 0.0)), camera(), near=0.0)
