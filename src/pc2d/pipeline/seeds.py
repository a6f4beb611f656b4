"""Several worlds, one table: an experiment run for each seed, then means and spreads per method and class.

One run's figure moves with the world and the machine (2-3 mIoU); a claim is only worth making where the
difference between two methods exceeds that spread. ``run_seeds`` runs (or resumes) ``<out>/seed-<k>`` for each
seed and writes ``<out>/seeds_summary.json`` and ``<out>/seeds_report.md``. ``per_seed`` and ``stats`` are shared
with the other multi-seed experiment (``pc2d.rare.seeds``).
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from pc2d.io import write_json, write_text

SECTIONS = ("methods", "val", "train_labels")
T = TypeVar("T")


def per_seed(run: Callable[[int, Path], T], seeds: Sequence[int], out: str | Path) -> list[T]:
    """``run(seed, <out>/seed-<seed>)`` for each seed in order (each run resumes its own folder)."""
    return [run(k, Path(out) / f"seed-{k}") for k in seeds]


def stats(values: Sequence[float | None]) -> dict[str, Any]:
    """Mean, sample standard deviation (0 for one value), median, min, max and the values (None dropped)."""
    xs = [float(v) for v in values if v is not None]
    if not xs:
        return {"mean": None, "std": None, "median": None, "min": None, "max": None, "values": list(values)}
    return {"mean": statistics.fmean(xs), "std": statistics.stdev(xs) if len(xs) > 1 else 0.0,
            "median": statistics.median(xs), "min": min(xs), "max": max(xs), "values": list(values)}


def aggregate(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """Per section (test, val, train labels), method and class: the statistics over the runs' summaries."""
    first = summaries[0]
    out: dict[str, Any] = {"name": first["name"], "source": first["source"], "target": first["target"],
                           "taxonomy": first["taxonomy"], "classes": first["classes"],
                           "seeds": [s.get("seed") for s in summaries]}
    for section in SECTIONS:
        methods = first.get(section, {})
        out[section] = {m: {"miou": stats([s[section][m]["miou"] for s in summaries]),
                            "iou": {c: stats([s[section][m]["iou"].get(c) for s in summaries])
                                    for c in first["classes"]}} for m in methods}
    out["confusion"] = {section: {m: confusion_sum([s[section][m].get("confusion") for s in summaries])
                                  for m in first.get(section, {})} for section in SECTIONS}
    out["gap_closed_percent"] = stats([s.get("gap_closed_percent") for s in summaries])
    out["source_val_miou_2d"] = {k: stats([s["source_val_miou_2d"].get(k) for s in summaries])
                                 for k in first.get("source_val_miou_2d", {})}
    out.update(timing_stats(summaries))
    out["claims"] = claims(summaries)
    return out


def confusion_sum(matrices: list[list[list[int]] | None]) -> list[list[int]] | None:
    """The element-wise sum of the runs' confusion matrices (point counts); None when a run has none."""
    if not matrices or any(m is None for m in matrices):
        return None
    return np.sum(matrices, axis=0).tolist()


def timing_stats(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per stage and in total, the statistics of the runs' wall and CPU seconds (``timings_s``, ``cpu_s``)."""
    first = runs[0]
    out: dict[str, Any] = {key: {k: stats([r.get(key, {}).get(k) for r in runs]) for k in first.get(key, {})}
                           for key in ("timings_s", "cpu_s")}
    # the run's wall time (stages side by side overlap); the sum of the stages' for summaries from before it
    out["total_wall_s"] = stats([r.get("wall_s", sum(r["timings_s"].values())) for r in runs])
    out["total_cpu_s"] = stats([sum(r.get("cpu_s", {}).values()) for r in runs])
    return out


def claims(summaries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The comparisons the report makes, each with its per-seed differences and whether it holds on every seed
    and beyond the spread (mean difference larger than its standard deviation)."""
    pairs = [("methods", "finetuned", "source_only"), ("methods", "finetuned", "self_training"),
             ("train_labels", "pseudo_labels", "self_training_labels")]
    out = []
    for section, a, b in pairs:
        if not all(a in s.get(section, {}) and b in s.get(section, {}) for s in summaries):
            continue
        diffs = [_diff(s[section][a]["miou"], s[section][b]["miou"]) for s in summaries]
        d = stats(diffs)
        every = all(x is not None and x > 0 for x in diffs)
        out.append({"section": section, "better": a, "than": b, "difference": d, "every_seed": every,
                    "beyond_spread": every and d["mean"] is not None and d["mean"] > d["std"]})
    return out


def _diff(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def pm(st: dict[str, Any]) -> str:
    """``mean ± std`` with one decimal, or ``-``."""
    return "-" if st["mean"] is None else f"{st['mean']:.1f} ± {st['std']:.1f}"


def markdown(agg: dict[str, Any]) -> str:
    """The multi-seed report: mean ± std per method (mIoU, per class), the claims, the time per stage."""
    from pc2d.report.experiment import METHOD_TITLES

    classes = agg["classes"]
    lines = [f"# {agg['name']}: {agg['source']} -> {agg['target']}, world seeds {agg['seeds']}", "",
             "Mean ± standard deviation over the seeds (IoU %, SemanticKITTI/mmdet3d ignore rule). 3D models are "
             "scored on the target's test part (and its validation part, where settings are chosen); labels of "
             "the target's training scans on those scans.", ""]
    titles = {"methods": "Test part (reported)", "val": "Validation part", "train_labels": "Target training labels"}
    for section in SECTIONS:
        if not agg[section]:
            continue
        lines += [f"## {titles[section]}", "", "| method | mIoU | " + " | ".join(classes) + " |",
                  "|---" * (len(classes) + 2) + "|"]
        for m, r in agg[section].items():
            lines.append(f"| {METHOD_TITLES.get(m, m)} | **{pm(r['miou'])}** | "
                         + " | ".join(pm(r["iou"][c]) for c in classes) + " |")
        lines.append("")
    lines += ["## Claims", ""]
    for c in agg["claims"]:
        verdict = ("holds on every seed, beyond the spread" if c["beyond_spread"] else
                   "holds on every seed, within the spread" if c["every_seed"] else "does not hold on every seed")
        vals = ", ".join("-" if v is None else f"{v:+.1f}" for v in c["difference"]["values"])
        lines.append(f"- {c['better']} > {c['than']} ({c['section']}): {pm(c['difference'])} mIoU "
                     f"(per seed {vals}): {verdict}.")
    gap = agg["gap_closed_percent"]
    lines += ["", f"Share of the source-only -> oracle gap closed by the method: {pm(gap)} %.", "",
              "## Time per stage (s, mean over seeds)", "", "| stage | wall | CPU |", "|---|---|---|"]
    for k, st in agg["timings_s"].items():
        cpu = agg["cpu_s"].get(k, {"mean": None})["mean"]
        lines.append(f"| {k} | {st['mean']:.0f} | {'-' if cpu is None else round(cpu)} |")
    lines.append(f"| total (wall: stages side by side overlap) | {agg['total_wall_s']['mean']:.0f} | "
                 f"{agg['total_cpu_s']['mean']:.0f} |")
    return "\n".join(lines) + "\n"


def run_seeds(make_config: Callable[[int], Any], seeds: Sequence[int], out: str | Path,
              device: str | None = None, jobs: int = 1) -> dict[str, Any]:
    """Run (or resume) the experiment of ``make_config(seed)`` for each seed (up to ``jobs`` of its stages at a
    time); write and return the aggregate."""
    from pc2d.pipeline.experiment import run_experiment

    def summary(seed: int, folder: Path) -> dict[str, Any]:
        run_experiment(make_config(seed), folder, device=device, jobs=jobs)
        return json.loads((folder / "summary.json").read_text())

    out = Path(out)
    agg = aggregate(per_seed(summary, seeds, out))
    write_json(out / "seeds_summary.json", agg)
    write_text(out / "seeds_report.md", markdown(agg))
    return agg
