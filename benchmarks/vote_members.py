"""Which 2D members should vote: pseudo-labels of the demo target's validation sequence 10, per member and per
vote, scored against the labels of 10 (the only target labels that may choose a setting).

    python benchmarks/vote_members.py [--quick] [--seeds 0,1,2] [--demo DIR] [--work DIR]

Reads the 2D ensembles of a finished ``python benchmarks/demo.py`` run (``--demo``, default ``demo_seeds/``),
prepares sequence 10 of each seed's target world into ``--work`` and pseudo-labels it with the demo fusion preset
and ``fusion.modalities`` set to each variant. Writes ``benchmarks/results/vote_members.json``: per seed and
variant the pseudo-label mIoU, IoU per class and time. ``--quick``: seed 0, the full vote and one member.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from common import parser, report

VARIANTS = [["intensity", "depth", "normals"], ["intensity"], ["depth"], ["normals"], ["intensity", "normals"]]


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds of the demo run")
    p.add_argument("--demo", type=Path, default=Path("demo_seeds"), help="the finished demo run")
    p.add_argument("--work", type=Path, default=Path("vote_members"), help="scenes and pseudo-labels (resumed)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.config import load_config
    from pc2d.datasets.evaluate import evaluate
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]
    variants = VARIANTS[:2] if args.quick else VARIANTS
    cases = []
    for seed in seeds:
        run, work = args.demo / f"seed-{seed}", args.work / f"seed-{seed}"
        root = run / "simulate" / "target"
        scenes = work / "scenes10"
        prepare_dataset(load_config(PrepareConfig, ["demo", {"dataset": "semantickitti", "root": str(root),
                                                             "out": str(scenes), "split": "val",
                                                             "sequences": ["10"]}], group="scenes"))
        ensemble = load_ensemble(run / "train_2d" / "ensemble.yaml", args.device)
        for members in variants:
            name = "+".join(members)
            cfg = load_config(FusionConfig, ["demo", {"seed": seed, "modalities": members}], group="fusion")
            t0 = time.perf_counter()
            out = work / f"pseudo_{name}"
            pseudo_label_scenes(find_scenes(scenes), ensemble, cfg, out, device=args.device, progress=False)
            rec = evaluate("semantickitti", root, out, "common10", ["10"], progress=False).report("semantickitti")
            cases.append({"case": f"seed {seed}: {name}", "seed": seed, "members": name, "miou": rec["miou"],
                          "seconds": time.perf_counter() - t0, "iou": rec["iou"]})
    report("vote_members" if not args.quick else "vote_members_quick",
           {"seeds": seeds, "demo": str(args.demo), "work": str(args.work), "device": args.device,
            "note": "time: pseudo-labelling of sequence 10 (0 when resumed) and its scoring"},
           cases, args.out)


if __name__ == "__main__":
    main()
