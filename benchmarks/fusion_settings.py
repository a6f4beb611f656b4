"""Pseudo-labelling settings of the demo: which 2D members vote, how many views, at which inference scale, which
occlusion test. Pseudo-labels of the demo target's validation sequence 10 (the only target labels that may choose
a setting), scored against its labels, world seeds 0-2.

    python benchmarks/fusion_settings.py [--quick] [--seeds 0,1,2] [--demo DIR] [--work DIR] [--variants A,B]

Reads the 2D ensembles of a finished ``python benchmarks/demo.py`` run (``--demo``, default ``demo_seeds/``),
prepares sequence 10 of each seed's target world into ``--work`` and pseudo-labels it with the demo fusion preset
plus each variant's overrides (``demo as shipped``: none). Writes ``benchmarks/results/fusion_settings.json``: per
seed and variant the pseudo-label mIoU, IoU per class and time, and per variant the mean ± std over the seeds and
its difference from the shipped preset. ``--quick``: seed 0, the shipped preset and one member.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from common import parser, report, slug

VIEWS = {"car": 24, "conic": 24, "top": 6, "bottom": 6}  # fusion/demo: 60 views per scene


def views(factor: int) -> dict[str, int]:
    """The demo's view counts times ``factor`` (the same family proportions)."""
    return {family: n * factor for family, n in VIEWS.items()}


# name -> fusion overrides on top of the demo preset
VARIANTS: dict[str, dict[str, Any]] = {
    "demo as shipped": {},
    "depth": {"modalities": ["depth"]},
    "intensity": {"modalities": ["intensity"]},
    "normals": {"modalities": ["normals"]},
    "intensity+depth+normals": {"modalities": ["intensity", "depth", "normals"]},
    "z-buffer occlusion": {"occlusion": "zbuffer"},
    "kNN smoothing, 16 neighbours": {"smooth_k": 16},
    "hard votes": {"label_from": "votes"},
    "60 views, inference at 1.5x": {"infer_scale": 1.5},
    "60 views, inference at 2x": {"infer_scale": 2.0},
    "120 views": {"counts": views(2), "infer_scale": 1.0},
    "240 views": {"counts": views(4), "infer_scale": 1.0},
    "120 views, inference at 2x": {"counts": views(2), "infer_scale": 2.0},
    "240 views, inference at 2x": {"counts": views(4), "infer_scale": 2.0},
}


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds of the demo run")
    p.add_argument("--demo", type=Path, default=Path("demo_seeds"), help="the finished demo run")
    p.add_argument("--work", type=Path, default=Path("fusion_settings"), help="scenes and pseudo-labels (resumed)")
    p.add_argument("--variants", default="", help="comma-separated folder names of the variants to run (default: all)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.config import load_config
    from pc2d.datasets.evaluate import evaluate
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.pipeline.seeds import stats
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]
    names = ["demo as shipped", "intensity"] if args.quick else [
        n for n in VARIANTS if n == "demo as shipped" or not args.variants or slug(n) in args.variants.split(",")]
    cases, per_variant = [], {}
    for seed in seeds:
        run, work = args.demo / f"seed-{seed}", args.work / f"seed-{seed}"
        root = run / "simulate" / "target"
        scenes = work / "scenes10"
        prepare_dataset(load_config(PrepareConfig, ["demo", {"dataset": "semantickitti", "root": str(root),
                                                             "out": str(scenes), "split": "val",
                                                             "sequences": ["10"]}], group="scenes"))
        ensemble = load_ensemble(run / "train_2d" / "ensemble.yaml", args.device)
        for name in names:
            cfg = load_config(FusionConfig, ["demo", {"seed": seed, **VARIANTS[name]}], group="fusion")
            t0 = time.perf_counter()
            out = work / slug(name)
            pseudo_label_scenes(find_scenes(scenes), ensemble, cfg, out, device=args.device, progress=False)
            rec = evaluate("semantickitti", root, out, "common10", ["10"], progress=False).report("semantickitti")
            cases.append({"case": f"seed {seed}: {name}", "seed": seed, "variant": name, "miou": rec["miou"],
                          "seconds": time.perf_counter() - t0, "iou": rec["iou"]})
            per_variant.setdefault(name, []).append(rec["miou"])
    base = per_variant["demo as shipped"]
    summary = {name: {**stats(v), "minus_shipped": stats([round(x - b, 2) for x, b in zip(v, base)])}
               for name, v in per_variant.items()}
    path = report("fusion_settings" if not args.quick else "fusion_settings_quick",
                  {"seeds": seeds, "demo": str(args.demo), "work": str(args.work), "device": args.device,
                   "metric": "pseudo-label mIoU (common10) of validation sequence 10",
                   "note": "time: pseudo-labelling of sequence 10 (0 when resumed) and its scoring"},
                  cases, args.out)
    import json

    record = json.loads(path.read_text())
    record["summary"] = summary
    path.write_text(json.dumps(record, indent=2) + "\n")
    for name, s in summary.items():
        d = s["minus_shipped"]
        print(f"{name:<30} {s['mean']:5.1f} ± {s['std']:4.1f}   minus shipped {d['mean']:+5.1f} ± {d['std']:4.1f} "
              f"{d['values']}")


if __name__ == "__main__":
    main()
