"""The rare-class demo's pseudo-labelling settings against the paper's: traffic-sign IoU on the validation part of
the target (sequence 10, the only target labels that may choose a setting), world seeds 0-2.

    python benchmarks/rare_settings.py [--quick] [--seeds 0,1,2] [--rare DIR] [--work DIR]

Reads a finished ``python benchmarks/rare.py`` run (``--rare``, default ``rare_seeds/``): its worlds, scenes and
the three 2D models are shared (linked into each variant's folder under ``--work``); each variant pseudo-labels
the target again with its fusion settings for both arms and scores the validation part only (the test part is
never scored here). The demo as shipped is the run's own validation score. Writes
``benchmarks/results/rare_settings.json``: per seed and variant both arms' IoU and the gain, and per variant
their mean ± std over the seeds. ``--quick``: ``rare_tiny``, seed 0, one variant (a smoke run of the harness).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from common import link_stages, parser, report, slug

SHARED = ("worlds", "scenes", "method/pretrain", "method/finetune", "baseline/train")  # linked from the run
# name -> (what it sets, rare-config patch)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "mesh occlusion": ("the paper's occlusion test (the surfel mesh) in both arms instead of the point z-buffer",
                       {arm: {"fusion": {"occlusion": "mesh"}} for arm in ("baseline", "method")}),
    "method: four view families": ("the method votes with the paper's four families in equal numbers (15 each)",
                                   {"method": {"fusion": {"counts": {"car": 15, "conic": 15, "top": 15,
                                                                     "bottom": 15}}}}),
}


def run_variant(run: Path, folder: Path, preset: str, seed: int, patch: dict[str, Any], device: str) -> dict:
    """Both arms' pseudo-labels with the variant's settings, scored on the validation part."""
    from pc2d.config import load_config
    from pc2d.pipeline.runner import Context, run_stages
    from pc2d.rare.config import RareConfig
    from pc2d.rare.experiment import ARMS, STAGES, score, target_parts
    from pc2d.rare.seeds import seed_config

    link_stages(run, folder, SHARED)
    cfg = seed_config(load_config(RareConfig, [preset, patch, {"device": device}], group="rare"), seed)
    ctx = run_stages([s for s in STAGES if s.name != "score"], Context(cfg=cfg, out=folder, device=device))
    scenes = target_parts(ctx)[0]
    return {arm: score(cfg, scenes, Path(ctx.results[f"{arm}/pseudo_labels"]["root"])) for arm in ARMS}




def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds of the rare run")
    p.add_argument("--rare", type=Path, default=Path("rare_seeds"), help="the finished rare-class run")
    p.add_argument("--work", type=Path, default=Path("rare_settings"), help="variant runs (resumed)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.pipeline.seeds import stats

    preset = "rare_tiny" if args.quick else "rare_demo"
    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]
    names = list(VARIANTS)[:1] if args.quick else list(VARIANTS)
    cases, per_variant = [], {}
    for seed in seeds:
        run = args.rare / f"seed-{seed}"
        shipped = json.loads((run / "rare.json").read_text())
        results = {"rare demo as shipped": {arm: shipped[arm]["val"] for arm in ("baseline", "method")}}
        for name in names:
            results[name] = run_variant(run, args.work / f"seed-{seed}" / slug(name), preset, seed,
                                        VARIANTS[name][1], args.device)
        for name, rec in results.items():
            row = {"baseline_iou": rec["baseline"]["iou"], "method_iou": rec["method"]["iou"],
                   "gain": rec["method"]["iou"] - rec["baseline"]["iou"]}
            cases.append({"case": f"seed {seed}: {name}", "seed": seed, "variant": name, **row})
            for key, value in row.items():
                per_variant.setdefault(name, {}).setdefault(key, []).append(value)
    summary = {name: {key: stats(v) for key, v in rows.items()} for name, rows in per_variant.items()}
    path = report("rare_settings" if not args.quick else "rare_settings_quick",
                  {"seeds": seeds, "rare": str(args.rare), "work": str(args.work), "device": args.device,
                   "metric": "traffic-sign IoU (%) of the pseudo-labels of the validation part (sequence 10)",
                   "variants": {name: what for name, (what, _) in VARIANTS.items()}}, cases, args.out)
    record = json.loads(path.read_text())
    record["summary"] = summary
    path.write_text(json.dumps(record, indent=2) + "\n")
    for name, s in summary.items():
        print(f"{name:<28} baseline {s['baseline_iou']['mean']:5.1f} ± {s['baseline_iou']['std']:4.1f}  "
              f"method {s['method_iou']['mean']:5.1f} ± {s['method_iou']['std']:4.1f}  "
              f"gain {s['gain']['mean']:+5.1f} {s['gain']['values']}")


if __name__ == "__main__":
    main()
