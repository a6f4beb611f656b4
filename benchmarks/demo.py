"""`pc2d demo` over world seeds: quality (mean ± std per method) and time per stage (wall and CPU).

    python benchmarks/demo.py [--quick] [--seeds 0,1,2] [--work DIR] [--jobs 2]

Runs (or resumes) ``pc2d demo --seeds ...`` into ``--work`` (default ``demo_seeds/``) and records in
``benchmarks/results/demo.json`` the aggregate of ``seeds_summary.json`` (every figure the README quotes about
the demo) with one case per stage: median, min and max wall seconds over the seeds, CPU seconds and the peak
memory of the run, and the pseudo-labelling's seconds per phase; beside it ``demo_seeds_report.md`` (the
per-class tables) and ``demo_class_histograms.json`` (the worlds' class histograms and floor violations). ``--quick`` runs the tiny experiment on one seed instead (a
smoke run of the harness).
Seeds 0-2 are the development seeds: settings are chosen on them and on the validation sequence only.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from common import TIMING_NOTE, parser, report, stage_cases


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds")
    p.add_argument("--work", type=Path, default=Path("demo_seeds"), help="run folder (resumed when present)")
    p.add_argument("--jobs", type=int, default=2, help="stages side by side, as `pc2d demo --jobs` (default 2)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.config import load_config
    from pc2d.pipeline.config import ExperimentConfig
    from pc2d.pipeline.seeds import run_seeds

    preset = "tiny" if args.quick else "demo"
    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]

    def config(seed: int) -> ExperimentConfig:
        return load_config(ExperimentConfig, [preset], [f"seed={seed}"], group="experiments")

    agg = run_seeds(config, seeds, args.work, device=args.device, jobs=args.jobs)
    cases = stage_cases(agg)
    load = os.getloadavg()
    params = {"preset": preset, "seeds": seeds, "work": str(args.work), "device": args.device, "jobs": args.jobs,
              "load_average_at_end": [round(x, 2) for x in load],
              "note": TIMING_NOTE}
    path = report("demo" if not args.quick else "demo_quick", params, cases, args.out)
    record = json.loads(path.read_text())
    record["quality"] = {k: agg[k] for k in ("seeds", "classes", "methods", "val", "train_labels", "confusion",
                                             "gap_closed_percent", "source_val_miou_2d", "claims")}
    record["pseudo_label_phases_s"] = pseudo_label_phases(args.work, seeds)
    path.write_text(json.dumps(record, indent=2) + "\n")
    if not args.quick and args.out is None:
        (path.parent / "demo_seeds_report.md").write_text((args.work / "seeds_report.md").read_text())
        (path.parent / "demo_class_histograms.json").write_text(json.dumps(class_histograms(args.work, seeds)) + "\n")
    print((args.work / "seeds_report.md").read_text())


def pseudo_label_phases(work: Path, seeds: list[int]) -> dict:
    """Per seed, the pseudo-labelling's wall seconds per phase (render, model, occlusion, the 3D prior, ...), summed
    over the scenes' ``timings.json``: where that stage's time goes."""
    out: dict = {}
    for k in seeds:
        totals: dict[str, float] = {}
        for path in sorted((work / f"seed-{k}" / "pseudo_label" / "scenes").glob("*/timings.json")):
            for phase, seconds in json.loads(path.read_text()).items():
                totals[phase] = totals.get(phase, 0.0) + seconds
        out[str(k)] = {phase: round(seconds, 2) for phase, seconds in totals.items()}
    return out


def class_histograms(work: Path, seeds: list[int]) -> dict:
    """The worlds' class histograms per seed and role, with the common10 floor violations per sequence and split."""
    from pc2d.sim.histogram import floor_violations

    out: dict = {"command": "pc2d demo --seeds 0,1,2 (python benchmarks/demo.py): "
                            "<seed-K>/simulate/{source,target}/pc2d_class_histogram.json", "seeds": {}}
    for k in seeds:
        for role in ("source", "target"):
            hist = json.loads((work / f"seed-{k}" / "simulate" / role / "pc2d_class_histogram.json").read_text())
            violations = {f"common10_violations_per_{level}": floor_violations(hist, "common10", level=f"{level}s")
                          for level in ("sequence", "split")}
            out["seeds"].setdefault(str(k), {})[role] = {"histogram": hist, **violations}
    return out


if __name__ == "__main__":
    main()
