"""How well each occlusion test finds the points a virtual camera really sees, against ray-cast truth.

The synthetic world knows its surfaces: for every inference view of a prepared target scene, a candidate point
(in the image, camera depth in [1, 30] m) is truly visible when the ray from the camera to its closest point on
the static world mesh meets no triangle before it. Each occlusion test of the fusion (``none``,
``zbuffer``, the surfel ``mesh`` at 10 cm as in the presets, and finer surfel meshes at 5 cm) then keeps some
candidates; scored by precision and recall of "visible" (and their F1) over all views, with its time per view
(depth map + test; the mesh build once per scene). Two rows tighten the margin from the paper's 0.5 m to 0.2 m. Points of moving objects are left out of the scores: a
prepared scene accumulates them over time (a trail) while the truth mesh holds the static world only; the trails
still hide static points from the tests (not from the truth), so the same world is also scored without its
movers (``static``), where the mesh is the whole truth.

Scenes: the demo's target world (SemanticKITTI format, the demo's sim preset, sequence 00, the demo's prepare
preset); ``--quick``: the tiny world with 6-scan scenes.

    python benchmarks/occlusion.py [--quick] [--views N] [--tolerance M]
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

import common
import pc2d  # noqa: F401  (first: it sets passive OpenMP waiting, which must precede the torch import)
from pc2d.sim.config import FLOOR_KINDS

HIT_SLACK = 0.02  # m: a truth ray reaching its surface point this much early still reaches it
# name -> FusionConfig overrides of the paper's fusion preset (its delta 0.5 m, near 1 m, far 30 m)
TESTS = {
    "none": ["occlusion=none"],
    "zbuffer": ["occlusion=zbuffer"],
    "mesh 10 cm": ["occlusion=mesh", "mesh_voxel=0.1"],
    "mesh 5 cm": ["occlusion=mesh", "mesh_voxel=0.05"],
    "mesh 5 cm, splat 1.5": ["occlusion=mesh", "mesh_voxel=0.05", "mesh_splat=1.5"],
    "zbuffer, delta 0.2 m": ["occlusion=zbuffer", "delta=0.2"],
    "mesh 10 cm, delta 0.2 m": ["occlusion=mesh", "mesh_voxel=0.1", "delta=0.2"],
}


# the world without moving road users and pedestrians: its mesh is the whole truth (no trails in the scenes)
STATIC_WORLD = ["style.moving_per_100m=0", "style.pedestrians_per_100m=0",
                *(f"style.floor_passing.{kind}=0" for kind in FLOOR_KINDS["floor_passing"])]


def world_scenes(quick: bool, static: bool, tmp: Path) -> tuple[object, list[Path]]:
    """(sim config, prepared scene folders) of the target world, with or without its movers."""
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    sim = load_sim_config("semantickitti", "tiny" if quick else "demo",
                          ["sequences=[\"00\"]", *(STATIC_WORLD if static else [])])
    root = simulate(sim, tmp / "world", progress=False)
    over = [f"root={root}", f"out={tmp / 'scenes'}"] + (["scans_per_scene=6"] if quick else [])
    prep = load_config(PrepareConfig, ["tiny" if quick else "demo"], over, group="scenes")
    return sim, prepare_dataset(prep, progress=False)


def truth_mesh(sim: object, scene: object) -> tuple[np.ndarray, np.ndarray]:
    """The static world's triangles in the scene frame (the LiDAR frame of the scene's first scan)."""
    from pc2d.sim.simulate import lidar_mount, sequence_world

    world = sequence_world(sim, scene.meta["sequence"])
    start = int(scene.meta["frames"][0])
    T_world_scene = world.ego_pose(start / sim.lidar.rate_hz) @ lidar_mount(sim)
    T = np.linalg.inv(T_world_scene)
    return world.static.vertices @ T[:3, :3].T + T[:3, 3], world.static.triangles


def on_surface(caster: object, points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """(mask of the points within ``tolerance`` of the static mesh, their closest points on it): the others
    are movers' trails. Truth rays go to the closest point, so that a point a few cm under the ground (range
    noise) does not count as hidden by the ground itself at grazing angles."""
    import open3d as o3d

    closest = caster.compute_closest_points(o3d.core.Tensor(points))["points"].numpy()
    return np.linalg.norm(closest - points, axis=1) <= tolerance, closest


def truly_visible(caster: object, eye: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Whether the ray eye -> target (a point on the mesh) meets no triangle before it (2 cm slack)."""
    import open3d as o3d

    d = targets - eye
    dist = np.linalg.norm(d, axis=1)
    rays = np.concatenate([np.broadcast_to(eye, d.shape), d / dist[:, None]], 1).astype(np.float32)
    hit = caster.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    return hit >= dist - HIT_SLACK


def score_scene(scene: object, sim: object, views: int, tolerance: float, tmp: Path) -> dict[str, dict]:
    """Per test: true/false positives, false negatives and seconds over this scene's views."""
    import open3d as o3d
    import torch

    from pc2d.config import load_config
    from pc2d.fusion import FusionConfig
    from pc2d.fusion.backproject import in_view, occlusion_test
    from pc2d.fusion.pseudo_label import depth_source, inference_views
    from pc2d.render.zbuffer import render, to_tensor

    vertices, triangles = truth_mesh(sim, scene)
    caster = o3d.t.geometry.RaycastingScene()
    caster.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32)))
    points_np = np.array(scene.points, dtype=np.float32)
    static, closest = on_surface(caster, points_np, tolerance)
    points = to_tensor(points_np)
    counts = [f"counts.{f}={views}" for f in ("car", "conic", "top", "bottom")]
    out: dict[str, dict] = {}
    for name, over in TESTS.items():
        cfg = load_config(FusionConfig, ["paper"], counts + over, group="fusion")
        t0 = time.perf_counter()
        depth_of = depth_source(cfg, scene, tmp / f"mesh_{scene.name}_{name.replace(' ', '_').replace(',', '')}")
        build = time.perf_counter() - t0
        tally = {"tp": 0, "fp": 0, "fn": 0, "seconds": 0.0, "views": 0, "build_s": build}
        for _, cam in inference_views(scene, cfg):
            P = torch.as_tensor(cam.projection_matrix(), dtype=torch.float32)
            idx, pix, z = in_view(points, P, cam.width, cam.height, cfg.near, cfg.far)
            keep = static[idx.numpy()]
            idx, pix, z = idx[keep], pix[keep], z[keep]
            truth = truly_visible(caster, cam.position, closest[idx.numpy()])
            rendered = render(points, cam, 2, cfg.near, cfg.far)  # the pipeline renders every view anyway
            t0 = time.perf_counter()
            depth = depth_of(cam, rendered, pix, z)
            kept = idx if depth is None else occlusion_test(idx, pix, z, depth, cfg.delta)[0]
            tally["seconds"] += time.perf_counter() - t0
            said = np.isin(idx.numpy(), kept.numpy())
            tally["tp"] += int((said & truth).sum())
            tally["fp"] += int((said & ~truth).sum())
            tally["fn"] += int((~said & truth).sum())
            tally["views"] += 1
        out[name] = tally
    return out


def world_cases(quick: bool, static: bool, views: int, tolerance: float) -> tuple[list[dict], int]:
    """The table rows of one world (with or without movers) and its mean scene size."""
    from pc2d.scenes.scene import Scene

    with tempfile.TemporaryDirectory() as tmp:
        sim, dirs = world_scenes(quick, static, Path(tmp))
        scenes = [Scene.load(d) for d in dirs[:1 if quick else 2]]
        totals: dict[str, dict] = {}
        for scene in scenes:
            for name, t in score_scene(scene, sim, views, tolerance, Path(tmp)).items():
                acc = totals.setdefault(name, dict.fromkeys(t, 0))
                for k in acc:
                    acc[k] += t[k]
        points = int(np.mean([len(s.points) for s in scenes]))
    cases = []
    for name, t in totals.items():
        precision = t["tp"] / max(t["tp"] + t["fp"], 1)
        recall = t["tp"] / max(t["tp"] + t["fn"], 1)
        cases.append({"world": "static" if static else "demo", "test": name, "precision": round(100 * precision, 2),
                      "recall": round(100 * recall, 2),
                      "f1": round(200 * precision * recall / max(precision + recall, 1e-12), 2),
                      "ms_per_view": round(1000 * t["seconds"] / max(t["views"], 1), 1),
                      "build_s_per_scene": round(t["build_s"] / len(scenes), 2), "views": t["views"]})
    return cases, points


def main() -> None:
    p = common.parser(__doc__.split("\n")[0])
    p.add_argument("--views", type=int, default=None, help="inference views per family and scene")
    p.add_argument("--tolerance", type=float, default=0.1, help="m: a point this close to the static mesh is on it")
    args = p.parse_args()
    views = args.views or (2 if args.quick else 6)
    demo, points = world_cases(args.quick, False, views, args.tolerance)
    static, static_points = world_cases(args.quick, True, views, args.tolerance)
    common.report("occlusion", {"quick": args.quick, "views_per_family": views, "tolerance_m": args.tolerance,
                                "scenes_per_world": 1 if args.quick else 2, "points_per_scene": points,
                                "points_per_scene_static": static_points, "image": "1024x512"}, demo + static,
                  args.out)


if __name__ == "__main__":
    main()
