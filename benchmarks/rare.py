"""The rare-class demo over world seeds: traffic-sign IoU of both arms (mean ± std) and time per stage.

    python benchmarks/rare.py [--quick] [--seeds 0,1,2] [--work DIR]

Runs (or resumes) ``pc2d rare rare_demo --seeds ...`` into ``--work`` (default ``rare_seeds/``) and records in
``benchmarks/results/rare.json`` the aggregate of ``rare_seeds.json`` (the figures the README quotes about the
rare-class experiment) with one case per stage and the total: median, min and max wall seconds over the seeds,
mean CPU seconds and the peak memory of the run, and beside it ``rare_seeds.md``. ``--quick`` runs ``rare_tiny``
on one seed (a smoke run of the harness).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from common import TIMING_NOTE, parser, report, stage_cases


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds")
    p.add_argument("--work", type=Path, default=Path("rare_seeds"), help="run folder (resumed when present)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.rare.seeds import run_rare_seeds

    preset = "rare_tiny" if args.quick else "rare_demo"
    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]
    agg = run_rare_seeds(preset, seeds, args.work, [f"device={args.device}"])
    cases = stage_cases(agg)
    params = {"preset": preset, "seeds": seeds, "work": str(args.work), "device": args.device,
              "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
              "note": TIMING_NOTE}
    path = report("rare" if not args.quick else "rare_quick", params, cases, args.out)
    record = json.loads(path.read_text())
    record["quality"] = agg
    path.write_text(json.dumps(record, indent=2) + "\n")
    if not args.quick and args.out is None:
        (path.parent / "rare_seeds.md").write_text((args.work / "rare_seeds.md").read_text())


if __name__ == "__main__":
    main()
