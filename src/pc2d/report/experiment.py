"""The experiment report: ``summary.json``, a results table and ``report.md`` with its figures.

Written by the last stage of ``pc2d run`` / ``pc2d demo`` from what the earlier stages left on disk.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from pc2d.io import write_json, write_text
from pc2d.pipeline.runner import busy_seconds
from pc2d.report.figures import confusion_chart, iou_chart, label_panels, timings_chart

METHOD_TITLES = {
    "source_only": "3D source-only",
    "self_training": "3D self-training (baseline)",
    "pseudo_labels": "pseudo-labels (target train)",
    "self_training_labels": "self-training labels (target train)",
    "finetuned": "3D fine-tuned on pseudo-labels (method)",
    "oracle": "3D target-supervised (oracle, the method's schedule)",
    "oracle_scratch": "3D target-supervised from scratch",
}

# the terminal table's narrow column headers
METHOD_HEADERS = {"source_only": "source-\nonly", "self_training": "self-\ntraining",
                  "pseudo_labels": "pseudo-\nlabels", "finetuned": "fine-\ntuned", "oracle": "oracle",
                  "oracle_scratch": "oracle\nscratch"}


def summary(ctx: Any) -> dict[str, Any]:
    """The numbers of the run: per method mIoU, per-class IoU (percent) and the confusion matrix (point counts),
    seconds per stage and the run's wall time."""
    ev = ctx.results["evaluate"]

    def scores(table: dict[str, Any]) -> dict[str, Any]:
        return {m: {k: r[k] for k in ("miou", "iou", "confusion") if k in r} for m, r in table.items()}

    return {
        "name": ctx.cfg.name,
        "seed": ctx.cfg.seed,
        "source": ctx.cfg.source.dataset,
        "target": ctx.cfg.target.dataset,
        "taxonomy": ctx.cfg.taxonomy,
        "classes": ev["classes"],
        "methods": scores(ev["methods"]),  # 3D models on the test part, pseudo-labels on the training scans
        "val": scores(ev.get("val", {})),  # 3D models on the validation part: where settings are chosen
        "train_labels": scores(ev.get("train", {})),  # the method's and self-training's labels of the train scans
        "source_val_miou_2d": ctx.results.get("train_2d", {}).get("source_val_miou", {}),
        "timings_s": {k: round(v, 2) for k, v in ctx.timings.items()},
        "cpu_s": {k: round(v, 2) for k, v in ctx.cpu_timings.items()},
        # the stages' wall time together: less than their sum where they ran side by side (jobs > 1)
        "wall_s": round(run_wall_seconds(ctx), 2),
        "spans_s": spans(ctx.intervals),
    }


def run_wall_seconds(ctx: Any) -> float:
    """The stages' wall time together: overlapping stages count once; stages recorded by an older pc2d, without
    a start and an end, count as run one after another."""
    untimed = sum(t for k, t in ctx.timings.items() if k not in ctx.intervals)
    return busy_seconds(list(ctx.intervals.values())) + untimed


def spans(intervals: dict[str, tuple[float, float]]) -> dict[str, list[float]]:
    """Each stage's (start, end) in seconds after the first stage started, in the order they started: the run's
    time line."""
    t0 = min((a for a, _ in intervals.values()), default=0.0)
    order = sorted(intervals, key=lambda k: intervals[k][0])
    return {k: [round(intervals[k][0] - t0, 2), round(intervals[k][1] - t0, 2)] for k in order}


def gap_closed(methods: dict[str, dict[str, Any]]) -> float | None:
    """Fraction (percent) of the source-only -> oracle mIoU gap that the fine-tuned model closes."""
    try:
        lo, hi, got = (methods[m]["miou"] for m in ("source_only", "oracle", "finetuned"))
    except KeyError:
        return None
    if None in (lo, hi, got) or hi - lo <= 0:
        return None
    return 100.0 * (got - lo) / (hi - lo)


def gap_sentence(gap: float) -> str:
    """What ``gap_closed`` means in words; a negative share says the method lost to source-only."""
    if gap < 0:
        return f"The method falls below source-only (by {-gap:.0f}% of the source-only -> oracle gap)."
    return f"The method closes {gap:.0f}% of the source-only -> oracle gap."


def results_table(s: dict[str, Any]) -> Table:
    """A rich table that fits an 80-column terminal: one row per class, mIoU last, one column per method."""
    t = Table(title=f"{s['name']}: {s['source']} -> {s['target']} ({s['taxonomy']}), IoU %",
              caption="fine-tuned: the method; pseudo-labels: on the target training scans")
    t.add_column("class", no_wrap=True)
    for m in s["methods"]:
        t.add_column(METHOD_HEADERS.get(m, m), justify="right")
    for c in s["classes"]:
        t.add_row(c, *[_f(r["iou"].get(c)) for r in s["methods"].values()])
    t.add_row("mIoU", *[_f(r["miou"]) for r in s["methods"].values()], style="bold")
    return t


def markdown_table(s: dict[str, Any]) -> str:
    head = "| method | " + " | ".join(s["classes"]) + " | mIoU |"
    sep = "|---" * (len(s["classes"]) + 2) + "|"
    rows = [f"| {METHOD_TITLES.get(m, m)} | " + " | ".join(_f(r["iou"].get(c)) for c in s["classes"])
            + f" | **{_f(r['miou'])}** |" for m, r in s["methods"].items()]
    return "\n".join([head, sep, *rows])


def _f(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"


def scene_figure(ctx: Any, path: Path) -> Path | None:
    """One target scene coloured by ground truth, pseudo-label and (on a subset of its scans) the fine-tuned
    model's prediction."""
    from pc2d.fusion.outputs import load_result
    from pc2d.scenes.scene import Scene
    from pc2d.taxonomy import get_mapping, get_system

    from pc2d.pipeline.layout import scenes_dir

    dirs = sorted(p for p in scenes_dir(ctx, "target").iterdir() if (p / "meta.json").exists())
    if not dirs or "pseudo_label" not in ctx.results:
        return None
    pick = next((d for d in dirs if d.name == ctx.cfg.report_scene), dirs[0])
    scene = Scene.load(pick)
    system = get_system(ctx.cfg.taxonomy)
    keep = np.asarray(scene.scan_index) % 4 == 0  # every 4th scan: readable and quick to predict
    gt = get_mapping(scene.dataset, ctx.cfg.taxonomy)(np.asarray(scene.labels), "ignore")
    pseudo = np.asarray(load_result(Path(ctx.results["pseudo_label"]["root"]), scene.name).label)
    panels = {"ground truth": gt[keep], "pseudo-label": pseudo[keep]}
    pred = _scene_prediction(ctx, scene, keep)
    if pred is not None:
        panels["fine-tuned 3D model"] = pred
    return label_panels(np.asarray(scene.points)[keep], panels, system.palette, system.classes, path)


def _scene_prediction(ctx: Any, scene: Any, keep: np.ndarray) -> np.ndarray | None:
    """The fine-tuned model's labels of the kept scene points, each scan predicted whole, as `pc2d predict` does."""
    if "finetuned" not in ctx.results:
        return None
    from pc2d.formats import get_format
    from pc2d.models3d.checkpoint import load_minkunet
    from pc2d.models3d.predict import confidence, predict_scans
    from pc2d.pipeline.layout import data_root

    model, meta = load_minkunet(ctx.results["finetuned"]["checkpoint"], ctx.device)
    native = get_format(scene.dataset).open(data_root(ctx, "target"), scene.meta.get("nuscenes_version") or None)
    scans = {scan.frame: scan for scan in native.scans(str(scene.meta["sequence"]), all_sweeps=True)}
    scan_index, point_index = np.asarray(scene.scan_index), np.asarray(scene.point_index)
    out = np.zeros(len(scan_index), np.int64)
    wanted = ((s, native.points(scans[scene.scans[s]])) for s in np.unique(scan_index[keep]))
    for s, probs in predict_scans(model, wanted, meta["cfg"].data):
        sel = scan_index == s
        out[sel] = confidence(probs)[1][point_index[sel]]
    return out[keep]


def write_report(ctx: Any) -> dict[str, Any]:
    """Write summary.json, report.md and the figures; print the results table."""
    out = Path(ctx.out)
    s = summary(ctx)
    figures: dict[str, Path | None] = {}
    fig_dir = out / "report"
    figures["iou"] = iou_chart({METHOD_TITLES.get(m, m): r["iou"] for m, r in s["methods"].items()},
                               s["classes"], fig_dir / "iou.png")
    figures["timings"] = timings_chart(s["spans_s"], fig_dir / "timings.png")
    figures["confusion"] = confusion_figure(s, fig_dir / "confusion.png")
    figures["scene"] = scene_figure(ctx, fig_dir / "scene.png")
    figures["views"] = views_figure(ctx, fig_dir / "pc2d_views.png")
    gap = gap_closed(s["methods"])
    s["gap_closed_percent"] = None if gap is None else round(gap, 1)
    write_json(out / "summary.json", s)
    write_text(out / "report.md", markdown_report(s, figures, out))
    Console().print(results_table(s))
    if gap is not None:
        Console().print(gap_sentence(gap))
    return {"summary": str(out / "summary.json"), "report": str(out / "report.md")}


def confusion_figure(s: dict[str, Any], path: Path) -> Path | None:
    """Where each class's points go, source-only beside fine-tuned, on the validation part (where settings are
    chosen; the test part when there is none)."""
    part = s["val"] or s["methods"]
    shown = {METHOD_TITLES[m]: np.asarray(part[m]["confusion"]) for m in ("source_only", "finetuned")
             if "confusion" in part.get(m, {})}
    if not shown:
        return None
    where = "validation part" if s["val"] else "test part"
    return confusion_chart(shown, s["classes"], path, title=f"Ground truth -> prediction (% of each row), {where}")


def views_figure(ctx: Any, path: Path) -> Path | None:
    """Sample PC2D views of a source scene: one row per view, columns = the ensemble's modalities + labels;
    rendered with the PC2D settings the 2D models were trained on."""
    from pc2d.config import load_config
    from pc2d.pc2d_datasets.config import PC2DConfig
    from pc2d.pc2d_datasets.preview import preview_mosaic, write_preview

    from pc2d.pipeline.layout import scenes_dir, train2d_config

    dirs = sorted(p for p in scenes_dir(ctx, "source").iterdir() if (p / "meta.json").exists())
    if not dirs:
        return None
    data = train2d_config(ctx).data
    cfg = load_config(PC2DConfig, [data.pc2d_preset], data.pc2d_overrides, group="pc2d")
    mosaic = preview_mosaic(dirs[:1], ctx.cfg.models2d.modalities, ctx.cfg.taxonomy, cfg, per_family=1,
                            seed=ctx.cfg.seed)
    return write_preview(path, mosaic)


def markdown_report(s: dict[str, Any], figures: dict[str, Path | None], out: Path) -> str:
    """The report's Markdown text."""
    def img(key: str, alt: str) -> str:
        p = figures.get(key)
        return f"![{alt}]({p.relative_to(out).as_posix()})\n" if p else ""

    gap = s.get("gap_closed_percent")
    m = s["methods"]
    lines = [
        f"# {s['name']}: {s['source']} -> {s['target']}",
        "",
        "Unsupervised domain adaptation by multi-view projection (Seg3DbyPC2D). IoU in percent on the target's "
        "held-out scans (3D models) and on the target's training scans (pseudo-labels), SemanticKITTI/mmdet3d "
        "ignore rule (an ignore prediction on a labelled point counts as a miss).",
        "",
        markdown_table(s),
        "",
    ]
    if gap is not None:
        lines += [f"Fine-tuning on the pseudo-labels moves mIoU from {_f(m['source_only']['miou'])} (source-only) "
                  f"to {_f(m['finetuned']['miou'])}; the oracle reaches {_f(m['oracle']['miou'])}. "
                  f"{gap_sentence(gap)}", ""]
    if s.get("val"):
        lines += ["## Validation part (where settings are chosen)", "",
                  markdown_table({**s, "methods": s["val"]}), ""]
    if s.get("train_labels"):
        lines += ["## Labels of the target training scans: the method's pseudo-labels and self-training's", "",
                  "Self-training's labels are its source model's predictions of the same scans, before its "
                  "selection; both are scored on every labelled point.", "",
                  markdown_table({**s, "methods": s["train_labels"]}), ""]
    if s.get("source_val_miou_2d"):
        lines += ["2D members on held-out source views (mIoU): " + ", ".join(
            f"{k} {_f(None if v is None else 100 * v)}" for k, v in s["source_val_miou_2d"].items()), ""]
    lines += ["## Per-class IoU", "", img("iou", "per-class IoU"),
              "## Where each class's points go (ground truth rows, predictions columns)", "",
              img("confusion", "confusion matrices"),
              "## A target scene: ground truth, pseudo-labels, fine-tuned model", "", img("scene", "target scene"),
              "## PC2D views of a source scene (rows: car, conic, top, bottom; columns: modalities, labels)", "",
              img("views", "PC2D views"),
              "## Time per stage (s)", "", img("timings", "timings"),
              "| stage | wall s | CPU s |", "|---|---|---|",
              *[f"| {k} | {v:.1f} | {s.get('cpu_s', {}).get(k, float('nan')):.0f} |"
                for k, v in s["timings_s"].items()],
              f"| all stages (wall: side by side where they overlapped) | {s['wall_s']:.1f} | "
              f"{sum(s.get('cpu_s', {}).values()):.0f} |", ""]
    return "\n".join(lines)
