"""MinkUNet (spconv) training-step time, inference scans/s and peak memory for each models3d preset.

Scans are synthetic 64-beam LiDAR sweeps (ground, a ring of buildings, poles), ~SemanticKITTI-sized in the full
run. A training step = voxelise + augment the preset's batch, forward, backward, optimiser step; inference =
``predict_scan`` on one scan (voxelise, forward, per-point labels), and per scan of ``PREDICT_BATCH`` scans
predicted as ``predict_dataset`` does (``predict_scans``: in batches of at most ``PREDICT_BATCH`` scans and
``PREDICT_VOXELS`` voxels), with ``batched_speedup`` = one scan's time / a batched scan's; the same for the demo's
scan size (``small scans``: a quarter of the points of each scan). CPU by default (``--device cuda`` on a GPU).
Peak RSS is the process high-water mark, so cases run from small to large.

    python benchmarks/models3d.py --quick        # tiny + demo, 32-beam scans
    python benchmarks/models3d.py                # tiny, demo, paper (one paper step: slow on a CPU)
    python benchmarks/models3d.py --quick --scans DIR   # the first four scans of a velodyne/ folder instead
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from common import parser, report, time_case  # noqa: E402


def lidar_scan(rng: np.random.Generator, beams: int, azimuths: int) -> np.ndarray:
    """(N, 4) first returns of a spinning LiDAR at 1.73 m: ground, buildings at 15-40 m, a few poles."""
    el = np.deg2rad(np.linspace(-25.0, 3.0, beams))[:, None]
    az = np.linspace(-np.pi, np.pi, azimuths, endpoint=False)[None, :] + rng.normal(0, 1e-3, (beams, azimuths))
    wall = 15.0 + 25.0 * (0.5 + 0.5 * np.sin(3 * az) ** 2)  # horizontal distance of the building ring
    r_ground = np.where(el < 0, 1.73 / np.tan(-np.minimum(el, -1e-3)), np.inf)
    r = np.minimum(r_ground, wall)
    z = np.where(r_ground <= wall, -1.73, np.tan(el) * wall)
    keep = (z < 8.0) & (r < 80.0)
    x, y = r * np.cos(az), r * np.sin(az)
    pts = np.stack([x[keep], y[keep], z[keep]], 1)
    pts += rng.normal(0, 0.01, pts.shape)
    remission = np.where(pts[:, 2] < -1.6, 0.2, 0.5) + rng.normal(0, 0.05, len(pts))
    return np.c_[pts, np.clip(remission, 0, 1)].astype(np.float32)


def bench_preset(name: str, scans: list[np.ndarray], device: str, repeat: int) -> dict:
    import torch

    from pc2d.config import load_config
    from pc2d.models3d.augment import augment
    from pc2d.models3d.config import Train3DConfig
    from pc2d.models3d.minkunet import build_minkunet
    from pc2d.models3d.predict import PREDICT_BATCH, batch_tensors
    from pc2d.models3d.train import loss_fn, make_optimizer
    from pc2d.models3d.voxelize import collate, make_sample, normalise_intensity

    cfg = load_config(Train3DConfig, [name], group="models3d")
    dev = torch.device(device)
    model = build_minkunet(cfg.model, cfg.data.features, 11)
    model.bk.prepare(dev)
    model.to(dev).train()
    opt = make_optimizer(model, cfg, cfg.lr)
    rng = np.random.default_rng(0)
    batch_scans = [scans[i % len(scans)] for i in range(cfg.batch_size)]
    voxels = []

    def step() -> None:
        samples = []
        for s in batch_scans:
            labels = np.where(s[:, 2] < -1.6, 7, 10)
            samples.append(make_sample(augment(s[:, :3], cfg.augment, rng), normalise_intensity(s[:, 3], "equalise"),
                                       labels, cfg.data.voxel_size, cfg.data.features, 11))
        batch = collate(samples)
        feats, coords = batch_tensors(batch, dev)
        loss = loss_fn(model(feats, coords, batch["batch_size"]), torch.from_numpy(batch["labels"]).to(dev))
        opt.zero_grad()
        loss.backward()
        opt.step()
        voxels.append(len(coords))

    train = time_case(step, repeat=repeat, device=device)
    model.eval()
    group = [scans[i % len(scans)] for i in range(PREDICT_BATCH)]
    infer, batched = predict_times(model, group, cfg, repeat, device)
    small = [s[::4] for s in group]  # about the demo's scans: 29k points, 12k voxels of 0.15 m
    small_infer, small_batched = predict_times(model, small, cfg, repeat, device)
    case = {
        "preset": name, "arch": cfg.model.arch, "voxel_m": cfg.data.voxel_size, "batch": cfg.batch_size,
        "params_M": round(sum(p.numel() for p in model.parameters()) / 1e6, 3),
        "points_per_scan": int(np.mean([len(s) for s in batch_scans])),
        "voxels_per_batch": int(np.mean(voxels)),
        "train_step_s": train["median_s"], "train_step_min_s": train["min_s"], "train_step_max_s": train["max_s"],
        "infer_s_per_scan": infer["median_s"], "infer_scans_per_s": 1.0 / infer["median_s"],
        "infer_batched_s_per_scan": batched["median_s"] / PREDICT_BATCH, "predict_batch": PREDICT_BATCH,
        "batched_speedup": infer["median_s"] * PREDICT_BATCH / batched["median_s"],
        "small_scan_points": int(np.mean([len(s) for s in small])),
        "small_infer_s_per_scan": small_infer["median_s"],
        "small_batched_speedup": small_infer["median_s"] * PREDICT_BATCH / small_batched["median_s"],
        "peak_rss_mb": batched["peak_rss_mb"],
    }
    if "peak_cuda_mb" in infer:
        case["peak_cuda_mb"] = max(train.get("peak_cuda_mb", 0), batched["peak_cuda_mb"])
    return case


def predict_times(model, group: list[np.ndarray], cfg, repeat: int, device: str) -> tuple[dict, dict]:
    """Timings of predicting the first scan of ``group`` alone and of the whole group as ``predict_dataset``
    does."""
    from pc2d.models3d.predict import predict_scan, predict_scans

    alone = time_case(lambda: predict_scan(model, group[0], cfg), repeat=repeat, device=device)
    together = time_case(lambda: list(predict_scans(model, enumerate(group), cfg)), repeat=repeat, device=device)
    return alone, together


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch's default)")
    p.add_argument("--scans", type=Path, default=None,
                   help="a SemanticKITTI velodyne/ folder: time its first four scans instead of synthetic ones")
    args = p.parse_args()
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    beams, azimuths = (32, 1000) if args.quick else (64, 1800)
    presets = ["tiny", "demo"] if args.quick else ["tiny", "demo", "paper"]
    rng = np.random.default_rng(0)
    if args.scans:
        from pc2d.datasets.semantickitti import read_points

        scans = [read_points(f) for f in sorted(args.scans.glob("*.bin"))[:4]]
        if not scans:
            p.error(f"--scans {args.scans}: no .bin scans there")
    else:
        scans = [lidar_scan(rng, beams, azimuths) for _ in range(4)]
    cases = []
    for name in presets:
        repeat = args.repeat or (1 if name == "paper" else 3)
        cases.append(bench_preset(name, scans, args.device, repeat))
        print(cases[-1], flush=True)
    params = {"quick": args.quick, "device": args.device, "beams": beams, "azimuths": azimuths,
              "scans": str(args.scans) if args.scans else "synthetic",
              "torch_threads": torch.get_num_threads(), "load_average_1min": os.getloadavg()[0]}
    report("models3d", params, cases, args.out)


if __name__ == "__main__":
    main()
