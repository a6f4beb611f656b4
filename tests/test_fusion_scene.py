"""Pseudo-labelling whole scenes with an oracle member: exactness, occlusion, depth crop, outputs, resume."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pc2d.fusion import FusionConfig, OracleMember, pseudo_label_scene
from pc2d.scenes.scene import Scene, write_scene

WALL, CAR, FAR = 10, 1, 8  # common10: vegetation wall, car occluder, a sidewalk patch beyond 30 m
SK_RAW = {WALL: 70, CAR: 10, FAR: 48}  # SemanticKITTI raw ids of these classes


def grid(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, step: float) -> np.ndarray:
    """Points on an axis-aligned box's surface (a plane where one extent is zero)."""
    axes = [np.arange(a, b + 1e-6, step) if b > a else np.array([a]) for a, b in ((x0, x1), (y0, y1), (z0, z1))]
    faces = []
    for k in range(3):
        for v in ({axes[k][0], axes[k][-1]}):
            ax = [axes[j] if j != k else np.array([v]) for j in range(3)]
            faces.append(np.stack(np.meshgrid(*ax, indexing="ij"), -1).reshape(-1, 3))
    return np.unique(np.concatenate(faces), axis=0)


def make_scene(root: Path, num_scans: int = 2) -> tuple[Scene, np.ndarray]:
    """A wall 20 m ahead, a floating car-sized box 10 m ahead hiding part of it, a patch 40 m ahead; sensor
    poses along +x at 1.73 m. Returns the scene and its internal labels."""
    parts = [(grid(20, 20, -12, 12, -1.7, 4.3, 0.05), WALL),
             (grid(10, 12, -1, 1, -1.0, 1.0, 0.05), CAR),
             (grid(40, 40, -2, 2, -1.7, 0.3, 0.1), FAR)]
    pts = np.concatenate([p for p, _ in parts]).astype(np.float32)
    internal = np.concatenate([np.full(len(p), c) for p, c in parts]).astype(np.int64)
    raw = np.array([SK_RAW[c] for c in internal], np.int32)
    n = len(pts)
    poses = np.tile(np.eye(4), (num_scans, 1, 1))
    poses[:, 0, 3] = np.arange(num_scans) * 0.5
    scan_index = (np.arange(n) % num_scans).astype(np.int32)
    point_index = (np.arange(n) // num_scans).astype(np.int32)
    sizes = np.bincount(scan_index, minlength=num_scans) + 3  # 3 cropped points per scan
    normals = np.zeros_like(pts)
    normals[:, 0] = -1.0
    arrays = dict(points=pts, intensity=np.full(n, 0.5, np.float32), labels=raw, label_source=np.ones(n, np.uint8),
                  scan_index=scan_index, point_index=point_index, scan_sizes=sizes, poses=poses, normals=normals)
    meta = {"dataset": "semantickitti", "sequence": "00", "scans": [f"{i:06d}" for i in range(num_scans)],
            "extension": [False] * num_scans}
    return write_scene(root, arrays, meta), internal


def oracle(noise: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(taxonomy="common10", members=[OracleMember("common10", noise=noise)])


def cfg(**kw) -> FusionConfig:
    base = dict(counts={"car": 4, "conic": 2, "top": 1, "bottom": 1}, placement={"width": 192, "height": 96},
                render={"image_point_size": 1}, batch_size=5, occlusion="zbuffer")
    return FusionConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> tuple[Scene, np.ndarray]:
    return make_scene(tmp_path_factory.mktemp("fusion") / "00_000000_000001")


@pytest.mark.parametrize("occlusion", ["mesh", "zbuffer"])
def test_oracle_pseudo_labels_equal_ground_truth_on_every_seen_point(scene, occlusion: str, tmp_path) -> None:
    sc, gt = scene
    r = pseudo_label_scene(sc, oracle(), cfg(occlusion=occlusion), cache_dir=tmp_path)
    seen = r.seen > 0
    assert seen.mean() > 0.3
    assert np.array_equal(r.label[seen], gt[seen])
    assert (r.label[~seen] == 0).all() and (r.confidence[~seen] == 0).all()
    assert np.array_equal(r.votes.sum(1), r.seen)  # one member: one vote per view that saw the point
    np.testing.assert_allclose(r.confidence[seen], 1.0)


@pytest.mark.parametrize("occlusion", ["mesh", "zbuffer", "none"])
def test_occluder_votes_reach_the_wall_only_without_occlusion(scene, occlusion: str, tmp_path) -> None:
    sc, gt = scene
    r = pseudo_label_scene(sc, oracle(), cfg(occlusion=occlusion, counts={"car": 3}), cache_dir=tmp_path)
    wall = gt == WALL
    wall_car_votes = int(r.votes[wall, CAR].sum())
    assert r.votes[gt == CAR, CAR].sum() > 0
    if occlusion == "none":
        assert wall_car_votes > 100
    else:
        assert wall_car_votes == 0


def test_depth_range_crop(scene, tmp_path) -> None:
    sc, gt = scene
    r = pseudo_label_scene(sc, oracle(), cfg(counts={"car": 2}, occlusion="none"))
    assert r.seen[gt == FAR].sum() == 0  # 40 m away: beyond far = 30 m
    r = pseudo_label_scene(sc, oracle(), cfg(counts={"car": 2}, occlusion="none", far=60.0))
    assert r.seen[gt == FAR].sum() > 0
    r = pseudo_label_scene(sc, oracle(), cfg(counts={"car": 2}, occlusion="none", near=15.0))
    assert r.seen[gt == CAR].sum() == 0 and r.seen[gt == WALL].sum() > 0


def test_mesh_is_cached_in_the_output_folder(scene, tmp_path) -> None:
    sc, gt = scene
    a = pseudo_label_scene(sc, oracle(), cfg(occlusion="mesh", counts={"car": 2}), cache_dir=tmp_path)
    assert (tmp_path / "mesh_vertices.npy").exists() and (tmp_path / "mesh.json").exists()
    stamp = (tmp_path / "mesh_vertices.npy").stat().st_mtime_ns
    b = pseudo_label_scene(sc, oracle(), cfg(occlusion="mesh", counts={"car": 2}), cache_dir=tmp_path)
    assert (tmp_path / "mesh_vertices.npy").stat().st_mtime_ns == stamp
    assert np.array_equal(a.scores, b.scores)


@pytest.mark.parametrize("occlusion", ["zbuffer", "mesh"])
def test_culling_by_cells_changes_nothing(scene, occlusion: str, tmp_path) -> None:
    sc, _ = scene
    kw = {"counts": {"car": 3, "conic": 2, "top": 1}, "render": {"image_point_size": 3},  # splats cross borders
          "occlusion": occlusion}
    on = pseudo_label_scene(sc, oracle(0.3), cfg(cull_cell=2.0, **kw), cache_dir=tmp_path)
    off = pseudo_label_scene(sc, oracle(0.3), cfg(cull_cell=0.0, **kw), cache_dir=tmp_path)
    assert np.array_equal(on.votes, off.votes) and np.array_equal(on.scores, off.scores)
    assert np.array_equal(on.seen, off.seen) and np.array_equal(on.label, off.label)
    assert on.seen.sum() > 0 and len(np.unique(on.label)) > 3  # noisy oracle: many classes, all in place


def test_frustum_cells_keep_every_visible_point(scene) -> None:
    import torch

    from pc2d.fusion.backproject import in_view
    from pc2d.render.cull import CellIndex
    from pc2d.fusion.pseudo_label import inference_views

    sc, _ = scene
    pts = torch.from_numpy(np.array(sc.points))
    cells = CellIndex(pts, 1.0)
    assert torch.equal(cells.points, pts[cells.order])
    assert cells.points.T.is_contiguous()  # column-major: each coordinate one contiguous row
    for _, cam in inference_views(sc, cfg()):
        P = torch.as_tensor(cam.projection_matrix(), dtype=torch.float32)
        full, full_pix, _ = in_view(pts, P, cam.width, cam.height, 1.0, 30.0)
        ranges = cells.ranges(cam, 1.0, 30.0, gap=0)
        part, part_pix, _ = in_view(cells.points, P, cam.width, cam.height, 1.0, 30.0, ranges)
        scene_index, by_scene = torch.sort(cells.order[part])
        assert torch.equal(scene_index, full) and torch.equal(part_pix[by_scene], full_pix)
        assert int((ranges[:, 1] - ranges[:, 0]).sum()) < len(pts)
        assert (ranges[1:, 0] > ranges[:-1, 1]).all()  # disjoint, ascending, separated runs


def test_runs_closer_than_the_gap_merge(scene) -> None:
    import torch

    from pc2d.render.cull import CellIndex
    from pc2d.fusion.pseudo_label import inference_views

    sc, _ = scene
    cells = CellIndex(torch.from_numpy(np.array(sc.points)), 1.0)
    runs = [(cells.ranges(cam, 1.0, 30.0, gap=0), cam) for _, cam in inference_views(sc, cfg())]
    exact, cam = max(runs, key=lambda rc: len(rc[0]))
    merged = cells.ranges(cam, 1.0, 30.0, gap=len(sc.points))
    assert len(exact) > 1
    assert merged.tolist() == [[exact[0, 0].item(), exact[-1, 1].item()]]


def test_member_class_weights_scale_each_class_score(scene, tmp_path) -> None:
    sc, gt = scene
    member = OracleMember("common10", weight=2.0)
    member.class_weights = [1.0] * 11
    member.class_weights[WALL], member.class_weights[CAR] = 0.25, 3.0
    r = pseudo_label_scene(sc, SimpleNamespace(taxonomy="common10", members=[member]), cfg(), cache_dir=tmp_path)
    seen = r.seen > 0
    expected = 2.0 * np.array(member.class_weights)[gt[seen]] * r.seen[seen]
    np.testing.assert_allclose(r.scores[seen, gt[seen]], expected, rtol=1e-6)
    assert np.array_equal(r.label[seen], gt[seen])
