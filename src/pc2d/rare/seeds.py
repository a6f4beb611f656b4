"""The rare-class experiment on several worlds: one run per world seed, then mean ± std per arm.

One run's rare-class IoU moves by several points with the world (a scene more or less with signs), so the gain
of the method is only worth claiming where it exceeds that spread. World seed ``k`` shifts every seed of the
config by ``k``: the three simulated worlds (source, target, camera images) and the training runs; ``k = 0`` is
the config's own run. ``run_rare_seeds`` runs (or resumes) ``<out>/seed-<k>`` for each seed (the layout of one
run, ``pc2d.rare.experiment``) and writes ``<out>/rare_seeds.json`` and ``<out>/rare_seeds.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from pc2d.io import write_json, write_text
from pc2d.pipeline.seeds import per_seed, pm, stats, timing_stats
from pc2d.rare.config import RareConfig
from pc2d.rare.experiment import ARMS, load_rare_config, run_rare


def seed_config(cfg: RareConfig, k: int) -> RareConfig:
    """``cfg`` with every seed shifted by ``k`` (its worlds, its training runs)."""
    worlds = {w: replace(getattr(cfg, w), seed=getattr(cfg, w).seed + k) for w in ("source", "target", "camera_world")}
    return replace(cfg, seed=cfg.seed + k, **worlds)


def aggregate(results: list[dict[str, Any]], seeds: Sequence[int]) -> dict[str, Any]:
    """Per arm, the rare class's IoU and the mIoU over the runs (the test part, and under ``val`` the validation
    part where the runs have one); the gain of the method over the baseline; the wall and CPU seconds per stage."""
    first = results[0]
    val = {"val": part_stats([{arm: r[arm]["val"] for arm in ARMS} for r in results])} if first["method"].get("val") \
        else {}
    return {"class": first["class"], "taxonomy": first["taxonomy"], "seeds": list(seeds),
            **part_stats(results), **val, **timing_stats(results)}


def part_stats(scores: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean ± std of each arm's rare-class IoU and mIoU, and of the method's gain, over the runs' scores of one
    part of the target."""
    return {"arms": {arm: {m: stats([s[arm][m] for s in scores]) for m in ("iou", "miou")} for arm in ARMS},
            "gain": stats([s["method"]["iou"] - s["baseline"]["iou"] for s in scores])}


def markdown(agg: dict[str, Any]) -> str:
    """The multi-seed table: mean ± std and the per-seed values of each arm's rare-class IoU and mIoU."""
    def values(st: dict[str, Any]) -> str:
        return ", ".join("-" if v is None else f"{v:.1f}" for v in st["values"])

    lines = [f"# Rare classes: {agg['class']} IoU (%) of the target's pseudo-labels, world seeds {agg['seeds']}", "",
             f"Mean ± standard deviation over the seeds; mIoU over the classes of `{agg['taxonomy']}`."]
    parts = [("test part (the reported figures)", agg)] + ([("validation part (where settings are chosen)",
                                                              agg["val"])] if "val" in agg else [])
    for title, part in parts:
        lines += ["", f"## {title}", "", "| arm | IoU | per seed | mIoU |", "|---|---|---|---|"]
        for arm, what in ARMS.items():
            r = part["arms"][arm]
            lines.append(f"| {arm}: {what} | **{pm(r['iou'])}** | {values(r['iou'])} | {pm(r['miou'])} |")
        lines.append(f"| gain (method - baseline) | {pm(part['gain'])} | {values(part['gain'])} | |")
    lines += ["", f"Wall time per run: {pm(agg['total_wall_s'])} s."]
    return "\n".join(lines) + "\n"


def run_rare_seeds(config: RareConfig | str | Path, seeds: Sequence[int], out: str | Path,
                   overrides: Iterable[str] = (), echo: Any = print) -> dict[str, Any]:
    """Run (or resume) the experiment of ``config`` once per world seed; write, print and return the aggregate."""
    cfg = load_rare_config(config, overrides)
    out = Path(out)
    agg = aggregate(per_seed(lambda k, folder: run_rare(seed_config(cfg, k), folder, echo=echo), seeds, out), seeds)
    write_json(out / "rare_seeds.json", agg)
    write_text(out / "rare_seeds.md", markdown(agg))
    echo(markdown(agg))
    return agg
