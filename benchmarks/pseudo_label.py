"""Pseudo-labelling speed and memory, and the quality of the fusion variants on the synthetic world.

Speed (issue 7 goals, this machine): per-view time split into rendering, model inference, occlusion depth maps
and back-projection + voting for a 2M- and a 10M-point scene, SegFormer-b0 (random weights, built from its
config) at 512x256, 11 classes; goal: render + occlusion + back-projection <= half the model time per view
(``geometry_over_model`` <= 0.5, as wall time and as one-thread CPU time, the reliable figure on a shared
machine), and peak memory <= 8 GB for 10M points. The scenes are synthetic street canyons (road, sidewalks,
facades, parked boxes; 200 m long) written as prepared scene folders. Per-view times are the scene's phase
times over its views; the once-per-scene setup (cell index, mesh BVH, accumulators) and the final voting are
given per scene: a real run has 1000 views per scene and member (paper). Occlusion tests: the point z-buffer, the
surfel mesh of the presets' default voxel (10 cm) and that of the paper preset (5 cm).

Quality (beyond the paper): on two prepared scenes of the synthetic world (``pc2d simulate --preset tiny``,
SemanticKITTI format), a noisy oracle member (the rendered ground truth with 30% of its 16x16 tiles relabelled
at random in every view) stands in for the 2D ensemble, and the fusion variants are scored by mIoU on the
scene points (common10): plain score voting (the paper), vote counts, kNN smoothing of the scores in 3D, and
the unseen-point fill; also the occlusion tests (none / zbuffer / mesh) under the same oracle.

    python benchmarks/pseudo_label.py [--quick] [--skip-quality] [--skip-speed]
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import common
import pc2d  # noqa: F401  (first: it sets passive OpenMP waiting, which must precede the torch import)


def canyon(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``n`` points on a 200 m street canyon: road, sidewalks, facades, 60 parked boxes; common10 labels."""
    length = 200.0
    area = {"road": length * 14, "walk": length * 2 * 3, "facade": length * 2 * 12, "cars": 60 * 16.0}
    share = np.array(list(area.values())) / sum(area.values())
    k = rng.multinomial(n, share)

    def x(m: int) -> np.ndarray:
        return rng.uniform(0, length, m)

    road = np.c_[x(k[0]), rng.uniform(-7, 7, k[0]), np.zeros(k[0])]
    side = rng.choice([-1.0, 1.0], k[1])
    walk = np.c_[x(k[1]), side * rng.uniform(7, 10, k[1]), np.full(k[1], 0.15)]
    side = rng.choice([-1.0, 1.0], k[2])
    facade = np.c_[x(k[2]), side * 10.0, rng.uniform(0, 12, k[2])]
    car_x = rng.uniform(0, length, 60)
    car_y = rng.choice([-5.5, 5.5], 60)
    which = rng.integers(0, 60, k[3])
    car = np.c_[car_x[which] + rng.uniform(-2, 2, k[3]), car_y[which] + rng.uniform(-0.9, 0.9, k[3]),
                rng.uniform(0.2, 1.5, k[3])]
    pts = np.concatenate([road, walk, facade, car]).astype(np.float32)
    labels = np.repeat(np.array([40, 48, 50, 10], np.int32), k)  # SemanticKITTI raw: road, sidewalk, building, car
    normals = np.repeat(np.array([[0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0]], np.float32), k, axis=0)
    normals[len(road) + len(walk):len(road) + len(walk) + k[2], 1] = -np.sign(facade[:, 1])
    poses = np.tile(np.eye(4), (20, 1, 1))
    poses[:, 0, 3] = np.linspace(5, length - 5, 20)
    poses[:, 2, 3] = 1.73
    return {"points": pts, "labels": labels, "normals": normals, "poses": poses}


def write_canyon(root: Path, n: int) -> "object":
    """A prepared scene folder of ``n`` canyon points."""
    from pc2d.scenes.scene import write_scene

    a = canyon(n, np.random.default_rng(0))
    m = len(a["points"])
    scan_index = (np.arange(m) % 20).astype(np.int32)  # 20 "scans" interleaved
    arrays = {**a, "intensity": np.random.default_rng(1).random(m, dtype=np.float32),
              "label_source": np.ones(m, np.uint8), "scan_index": scan_index,
              "point_index": (np.arange(m) // 20).astype(np.int32), "scan_sizes": np.bincount(scan_index, minlength=20)}
    return write_scene(root, arrays, {"dataset": "semantickitti", "sequence": "00",
                                      "scans": [f"{i:06d}" for i in range(20)]})


def segformer_ensemble(device: str) -> SimpleNamespace:
    """One SegFormer-b0 member (random weights) on the intensity modality, common10."""
    from pc2d.models2d.config import Model2DConfig
    from pc2d.models2d.zoo import build_segmenter

    model = build_segmenter(Model2DConfig(name="segformer-b0"), 11).to(device).eval()
    return SimpleNamespace(taxonomy="common10", members=[SimpleNamespace(modality="intensity", model=model,
                                                                         weight=1.0)])


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


PHASES = ("render", "model", "occlusion", "backproject")
GEOMETRY = ("render", "occlusion", "backproject")


def timed_run(scene, ensemble, cfg, device: str, cache: Path, threads: int) -> tuple[dict[str, float], object]:
    """``pseudo_label_scene`` with ``threads`` torch threads; its phase timings (wall and process CPU)."""
    import torch

    from pc2d.fusion import pseudo_label_scene

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        result = pseudo_label_scene(scene, ensemble, cfg, device, cache_dir=cache, timings=timings)
        timings["scene"] = time.perf_counter() - t0
    finally:
        torch.set_num_threads(before)
    return timings, result


def speed_cases(quick: bool, device: str, tmp: Path) -> list[dict]:
    """Per-view phase times and the geometry / model ratio for each (points, occlusion) case.

    Each case runs twice: with the default torch threads for wall time, and with one thread for CPU time (the
    figure that the neighbours' load on a shared machine barely moves). The once-per-scene setup (cell index,
    mesh BVH, accumulators) and the final voting are reported per scene, not per view: a real scene has 1000
    views per member (paper), these runs only 16.
    """
    import torch

    from pc2d.config import load_config
    from pc2d.fusion import FusionConfig
    from pc2d.fusion.mesh import load_or_build_mesh

    views = {"car": 4, "conic": 2, "top": 1, "bottom": 1} if quick else {"car": 8, "conic": 4, "top": 2, "bottom": 2}
    nviews = sum(views.values())
    ensemble = segformer_ensemble(device)
    threads = torch.get_num_threads()
    cases = []
    paper_voxel = load_config(FusionConfig, ["paper"], group="fusion").mesh_voxel
    # case suffix -> occlusion test: the z-buffer, the surfel mesh of the presets' default voxel (10 cm), the
    # paper preset's (5 cm)
    tests = {"zbuffer": ("zbuffer", FusionConfig.mesh_voxel), "mesh": ("mesh", FusionConfig.mesh_voxel),
             f"mesh_{round(100 * paper_voxel)}cm": ("mesh", paper_voxel)}
    for n in ([2_000_000] if quick else [2_000_000, 10_000_000]):
        scene = write_canyon(tmp / f"canyon_{n}", n)
        for name, (occlusion, voxel) in tests.items():
            cache = tmp / f"cache_{n}_{voxel}"
            t0 = time.perf_counter()
            if occlusion == "mesh":
                load_or_build_mesh(cache, scene.points, scene.normals, voxel, 1.0)
            mesh_build = time.perf_counter() - t0
            cfg = FusionConfig(counts=views, placement={"width": 512, "height": 256}, batch_size=8,
                               occlusion=occlusion, mesh_voxel=voxel)
            wall, result = timed_run(scene, ensemble, cfg, device, cache, threads)
            seen = float((result.seen > 0).mean())
            del result  # not held through the second run: peak memory is one run's
            cpu1 = timed_run(scene, ensemble, cfg, device, cache, 1)[0] if device == "cpu" else None

            def ratio(t: dict | None, suffix: str) -> float | None:
                return None if t is None else sum(t[p + suffix] for p in GEOMETRY) / t["model" + suffix]

            case = {"case": f"{n // 1_000_000}M_{name}", "geometry_over_model_wall": ratio(wall, ""),
                    "geometry_over_model_cpu1": ratio(cpu1, "_cpu"),
                    "goal_met_cpu1": None if cpu1 is None else ratio(cpu1, "_cpu") <= 0.5,
                    "points": n, "views": nviews}
            case |= {f"{p}_ms": 1000 * wall[p] / nviews for p in PHASES}
            if cpu1 is not None:
                case |= {f"{p}_cpu1_ms": 1000 * cpu1[f"{p}_cpu"] / nviews for p in PHASES}
            case |= {"setup_s": wall["setup"], "setup_cpu1_s": None if cpu1 is None else cpu1["setup_cpu"],
                     "finalize_s": wall["finalize"], "mesh_build_s": mesh_build if occlusion == "mesh" else None,
                     "scene_s": wall["scene"], "seen_fraction": seen,
                     "peak_rss_mb": rss_mb()}
            cases.append(case)
            print(case, flush=True)
    print(f"\ngeometry (render + occlusion + back-projection) / model, per view; goal <= 0.5 "
          f"(wall: {threads} threads; cpu1: one-thread CPU time)")
    for c in cases:
        cpu = c["geometry_over_model_cpu1"]
        print(f"  {c['case']:<12} wall {c['geometry_over_model_wall']:.2f}   cpu1 "
              f"{'-' if cpu is None else f'{cpu:.2f}'}   goal {'met' if c['goal_met_cpu1'] else 'not met'}")
    print(flush=True)
    return cases


def miou(gt: np.ndarray, pred: np.ndarray) -> float:
    """mIoU (%) over the classes present in the ground truth (a predicted ignore is a miss; classes the small
    world does not have are left out, or the oracle's random relabelling would score them 0)."""
    from pc2d.metrics import ConfusionMatrix

    cm = ConfusionMatrix(11)
    cm.update(gt, pred)
    iou = cm.scores("semantickitti")["iou"]
    present = np.bincount(gt, minlength=11) > 0
    present[0] = False
    return round(100 * float(np.mean(iou[present])), 2)


def quality_cases(quick: bool, tmp: Path) -> list[dict]:
    """mIoU of the fusion variants under a noisy oracle on prepared scenes of the synthetic world."""
    from pc2d.config import load_config
    from pc2d.fusion import FusionConfig, OracleMember, pseudo_label_scene
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset
    from pc2d.scenes.scene import Scene
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    root = simulate(load_sim_config("semantickitti", "tiny"), tmp / "world", progress=False)
    pcfg = load_config(PrepareConfig, ["tiny"], [f"root={root}", f"out={tmp / 'world_scenes'}",
                                                 "scans_per_scene=6"], group="scenes")
    scenes = [Scene.load(p) for p in prepare_dataset(pcfg, progress=False)]
    oracle = OracleMember("common10", noise=0.3, block=16, seed=0)
    ensemble = SimpleNamespace(taxonomy="common10", members=[oracle])
    counts = {"car": 8, "conic": 8, "top": 2, "bottom": 2} if quick else {"car": 24, "conic": 24, "top": 6, "bottom": 6}
    base = {"counts": counts, "placement": {"width": 256, "height": 128}, "batch_size": 8, "occlusion": "mesh"}
    variants = {
        "paper: argmax of summed scores": {},
        "argmax of votes": {"label_from": "votes"},
        "kNN smoothing k=8 r=0.3 m": {"smooth_k": 8},
        "kNN smoothing k=16 r=0.5 m": {"smooth_k": 16, "smooth_radius": 0.5},
        "fill unseen k=3": {"fill_unseen_k": 3},
        "kNN smoothing k=16 + fill unseen": {"smooth_k": 16, "smooth_radius": 0.5, "fill_unseen_k": 3},
        "occlusion none": {"occlusion": "none"},
        "occlusion zbuffer": {"occlusion": "zbuffer"},
    }
    gts = [oracle.ground_truth(s) for s in scenes]
    cases = []
    for name, kw in variants.items():
        labels, seen = [], []
        for s in scenes:
            r = pseudo_label_scene(s, ensemble, FusionConfig(**{**base, **kw}), cache_dir=tmp / "mesh" / s.name)
            labels.append(r.label)
            seen.append(r.seen > 0)
        gt, lab, sn = np.concatenate(gts), np.concatenate(labels), np.concatenate(seen)
        cases.append({"case": name, "miou_all_points": miou(gt, lab), "miou_seen_points": miou(gt[sn], lab[sn]),
                      "seen_fraction": round(float(sn.mean()), 4)})
        print(cases[-1], flush=True)
    return cases


def main() -> None:
    p = common.parser(__doc__.splitlines()[0])
    p.add_argument("--skip-quality", action="store_true", help="only the speed cases")
    p.add_argument("--skip-speed", action="store_true", help="only the fusion-quality cases")
    args = p.parse_args()
    load_at_start = round(os.getloadavg()[0], 2)
    with tempfile.TemporaryDirectory(prefix="pc2d-bench-pl-") as d:
        tmp = Path(d)
        speed = [] if args.skip_speed else speed_cases(args.quick, args.device, tmp)
        quality = [] if args.skip_quality else quality_cases(args.quick, tmp)
    params = {"load_average_1m_at_start": load_at_start, "load_average_1m_at_end": round(os.getloadavg()[0], 2),
              "quick": args.quick, "device": args.device, "model": "segformer-b0 (random weights)",
              "resolution": "512x256", "classes": 11, "goal": "geometry_over_model <= 0.5 per view",
              "oracle_noise": {"tile_probability": 0.3, "tile": 16}}
    common.report("pseudo_label", params, speed + quality, args.out)


if __name__ == "__main__":
    main()
