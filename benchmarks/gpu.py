"""GPU timings of the paper presets: per-scene pseudo-labelling and the 2D / 3D training steps (issue 18 goals).

- pseudo-labelling: one 2M-point scene (the synthetic street canyon of ``pseudo_label.py``), 1000 views at
  1024x512 (250 per family), three members (intensity, depth, normals), Mask2Former-Swin-T with random weights
  built from its config, the paper's fusion preset (renders fed at 2x, the surfel-mesh occlusion test, mmseg
  scores); goal: at most 30 s per scene on one H100 (the paper: about 120 s per scene on an RTX 3070). The
  occlusion mesh is built once per scene and counted in the scene's time.
- 2D training step: the paper's preset (Mask2Former-Swin-L from scratch weights, batch 8 of 512x1024 crops, amp
  auto = bf16 on CUDA), forward + backward + AdamW step.
- 3D training step: the paper's MinkUNet34-w32 (mmdet3d layout, 4 input channels, 0.05 m voxels), 2 scans of
  120k points per step (one process of mmdet3d's 8 x 2).

Without CUDA it says so and exits without writing anything; ``--device cpu`` forces a (slow) CPU run, with
``--views`` and ``--points`` for a smoke test. ``--quick``: 25 views per family, the scene's time extrapolated
to 1000 views.

    python benchmarks/gpu.py [--quick] [--views N] [--points N] [--member-model M] [--train-model M]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import common
import pc2d  # noqa: F401  (first: it sets passive OpenMP waiting, which must precede the torch import)

MEMBERS = ("intensity", "depth", "normals")
PAPER_VIEWS_PER_FAMILY = 250


def ensemble(device: str, model_name: str) -> SimpleNamespace:
    """One randomly initialised model per modality (weights do not change the time)."""
    from pc2d.models2d.config import Model2DConfig
    from pc2d.models2d.zoo import build_segmenter

    members = [SimpleNamespace(modality=m, model=build_segmenter(Model2DConfig(model_name), 11).to(device).eval(),
                               weight=1.0) for m in MEMBERS]
    return SimpleNamespace(taxonomy="common10", members=members)


def pseudo_label_case(device: str, points: int, views: int, model_name: str, tmp: Path) -> dict:
    """Per-scene seconds of the paper's pseudo-labelling, extrapolated from ``views`` per family to 250."""
    from pc2d.config import load_config
    from pc2d.fusion import FusionConfig
    from pc2d.fusion.mesh import load_or_build_mesh
    from pseudo_label import timed_run, write_canyon

    import torch

    scene = write_canyon(tmp / "canyon", points)
    cache = tmp / "cache"
    cfg = load_config(FusionConfig, ["paper"], [f"counts.{f}={views}" for f in ("car", "conic", "top", "bottom")],
                      group="fusion")
    t0 = time.perf_counter()
    load_or_build_mesh(cache, scene.points, scene.normals, cfg.mesh_voxel, cfg.mesh_splat)
    mesh_s = time.perf_counter() - t0
    members = ensemble(device, model_name)
    timed_run(scene, members, load_config(FusionConfig, ["paper"], [f"counts.{f}=1" for f in
                                                                     ("car", "conic", "top", "bottom")],
                                          group="fusion"), device, cache, torch.get_num_threads())  # warm-up
    wall, _ = timed_run(scene, members, cfg, device, cache, torch.get_num_threads())
    n = 4 * views
    per_view = {p: wall[p] / n for p in ("render", "model", "occlusion", "backproject")}
    once = wall["setup"] + wall["finalize"] + mesh_s
    scene_s = once + sum(per_view.values()) * 4 * PAPER_VIEWS_PER_FAMILY
    return {"case": f"pseudo-label {points // 1000}k points, {len(MEMBERS)} x {model_name}",
            "views_run": n, "scene_s_1000_views": scene_s, "goal_s": 30.0, "goal_met": scene_s <= 30.0,
            **{f"{p}_ms_per_view": 1000 * v for p, v in per_view.items()}, "mesh_build_s": mesh_s,
            "setup_and_vote_s": wall["setup"] + wall["finalize"]}


def train_2d_case(device: str, model_name: str, batch: int, repeat: int) -> dict:
    """Seconds per training step of the paper's 2D preset (random weights: no download)."""
    import torch

    from pc2d.config import load_config
    from pc2d.models2d.config import Train2DConfig
    from pc2d.runtime import autocast, autocast_dtype
    from pc2d.models2d.train import param_groups
    from pc2d.models2d.zoo import build_segmenter

    cfg = load_config(Train2DConfig, ["paper"], [f"model.name={model_name}", "model.backbone_pretrained=null"],
                      group="models2d")
    dev = torch.device(device)
    model = build_segmenter(cfg.model, 11).to(dev).train()
    opt = torch.optim.AdamW(param_groups(model, cfg), lr=cfg.optim.lr)
    dtype = autocast_dtype(cfg.amp, dev)
    gen = torch.Generator().manual_seed(0)
    images = torch.rand(batch, 3, cfg.augment.crop_height, cfg.augment.crop_width, generator=gen).to(dev)
    labels = torch.randint(0, 11, (batch, cfg.augment.crop_height // 64, cfg.augment.crop_width // 64),
                           generator=gen).repeat_interleave(64, 1).repeat_interleave(64, 2).to(dev)

    def step() -> None:
        with autocast(dtype, dev):
            loss = model(images, labels)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip)
        opt.step()

    t = common.time_case(step, repeat, device=device)
    return {"case": f"2D train step {model_name}, batch {batch} at {cfg.augment.crop_width}x{cfg.augment.crop_height}",
            "step_s": t["median_s"], "min_s": t["min_s"], "dtype": str(dtype), "peak_cuda_mb": t.get("peak_cuda_mb")}


def train_3d_case(device: str, points: int, repeat: int) -> dict:
    """Seconds per training step of the paper's MinkUNet34-w32 on 2 synthetic scans."""
    import torch
    import torch.nn.functional as F

    from pc2d.config import load_config
    from pc2d.models3d.config import Train3DConfig, run_lr
    from pc2d.models3d.minkunet import build_minkunet
    from pc2d.models3d.predict import batch_tensors
    from pc2d.models3d.train import make_optimizer
    from pc2d.models3d.voxelize import collate, make_sample
    from pseudo_label import canyon

    cfg = load_config(Train3DConfig, ["paper"], group="models3d")
    dev = torch.device(device)
    model = build_minkunet(cfg.model, cfg.data.features, 20)
    model.bk.prepare(dev)
    model.to(dev).train()
    opt = make_optimizer(model, cfg, run_lr(cfg, 1))
    rng = np.random.default_rng(0)
    scans = []
    for _ in range(cfg.batch_size):
        a = canyon(points, rng)
        xyz = a["points"] - np.array([100.0, 0.0, 1.73], np.float32)  # sensor-centred, like a scan
        scans.append(make_sample(xyz, rng.random(len(xyz)).astype(np.float32), rng.integers(1, 20, len(xyz)),
                                 cfg.data.voxel_size, cfg.data.features, 20))
    batch = collate(scans)
    feats, coords = batch_tensors(batch, dev)
    labels = torch.from_numpy(batch["labels"]).to(dev)

    def step() -> None:
        loss = F.cross_entropy(model(feats, coords, batch["batch_size"]), labels, ignore_index=0)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    t = common.time_case(step, repeat, device=device)
    return {"case": f"3D train step MinkUNet34-w32, {cfg.batch_size} scans of {points // 1000}k points",
            "voxels": int(len(coords)), "step_s": t["median_s"], "min_s": t["min_s"],
            "peak_cuda_mb": t.get("peak_cuda_mb")}


def main() -> None:
    import torch

    p = common.parser(__doc__.split("\n")[0])
    p.set_defaults(device="cuda")
    p.add_argument("--views", type=int, default=None, help="views per family of the pseudo-labelling case")
    p.add_argument("--points", type=int, default=2_000_000, help="points of the pseudo-labelling scene")
    p.add_argument("--member-model", default="mask2former-swin-tiny", help="2D model of the pseudo-labelling")
    p.add_argument("--train-model", default="mask2former-swin-large", help="2D model of the training step")
    p.add_argument("--train-batch", type=int, default=8, help="2D training batch (the paper's 8)")
    p.add_argument("--scan-points", type=int, default=120_000, help="points per scan of the 3D training step")
    args = p.parse_args()
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print("benchmarks/gpu.py: skipped, no CUDA device (torch.cuda.is_available() is False); nothing written. "
              "Run it on a GPU machine, or pass --device cpu for a slow CPU run.")
        sys.exit(0)
    views = args.views or (25 if args.quick else PAPER_VIEWS_PER_FAMILY)
    repeat = args.repeat if args.repeat is not None else (3 if args.quick else 10)
    with tempfile.TemporaryDirectory() as tmp:
        cases = [pseudo_label_case(args.device, args.points, views, args.member_model, Path(tmp)),
                 train_2d_case(args.device, args.train_model, args.train_batch, repeat),
                 train_3d_case(args.device, args.scan_points, repeat)]
    common.report("gpu", {"device": args.device, "views_per_family": views, **{k: getattr(args, k) for k in (
        "points", "member_model", "train_model", "train_batch", "scan_points", "repeat")}}, cases, args.out)


if __name__ == "__main__":
    main()
