"""``pc2d adapt``: a labelled source and your own unlabelled scan folder in, a fine-tuned model and every scan
labelled in its own file type out, with a report that needs no ground truth.

The method's stages of ``pc2d run`` (``pipeline.experiment``), with the scan folder as the target and every
scan of it used: simulate (the source, unless a root is given) -> prepare (the folder's poses by KISS-ICP when
missing, its sensor height measured) -> source_only -> train_2d -> pseudo_label -> finetuned -> predict (every
target scan, written back as LAS ``classification``, a PLY/PCD ``label`` column or ``.label`` files beside
``.bin`` scans, ids of ``classes.txt``) -> adapt_report (class shares, the pseudo-label vote confidences, the
share of points some view saw, pictures of a few scans coloured by prediction). Resumable like ``pc2d run``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.pipeline.config import DataSpec, ExperimentConfig
from pc2d.pipeline.runner import Context, Stage, run_stages

METHOD_STAGES = ("simulate", "prepare", "source_only", "train_2d", "pseudo_label", "finetuned")
PICTURES = 3  # scans shown in the report: first, middle, last
PICTURE_RADIUS = 40.0  # m around the sensor shown in the pictures


def adapt_config(preset: str, target: str | Path, source_dataset: str | None = None,
                 source_root: str | Path | None = None, intensity_range: float | None = None,
                 overrides: list[str] = ()) -> ExperimentConfig:
    """The experiment preset with the scan folder as target (all of it) and only the method's own model.

    ``source_root`` replaces the preset's source by a real dataset of format ``source_dataset`` (its paper
    training split, ``pc2d.datasets.splits``);
    ``intensity_range`` is the target sensor's full intensity scale (default: guessed from the scans).
    """
    from pc2d.config import load_config

    cfg = load_config(ExperimentConfig, [preset], list(overrides), group="experiments")
    source = cfg.source
    if source_root is not None:
        source = replace(source, dataset=source_dataset or source.dataset, root=str(source_root), train=[],
                         train_split="train")
    target_spec = DataSpec(dataset="folder", root=str(Path(target).resolve()), train_split="all",
                           test_split="all")
    prepare = cfg.prepare
    if intensity_range is not None:
        prepare = replace(prepare, overrides=[*prepare.overrides, f"intensity_range={intensity_range}"])
    return replace(cfg, source=source, target=target_spec, prepare=prepare, methods=["finetuned"])


def predict_stage(ctx: Context) -> dict[str, Any]:
    """Predict every target scan with the fine-tuned model; write the labels back in the scans' file type."""
    from pc2d.datasets.folder import Sequence, write_labelled, write_legend
    from pc2d.datasets.semantickitti import read_labels
    from pc2d.models3d.config import DataConfig
    from pc2d.models3d.predict import predict_dataset

    root = ctx.cfg.target.root
    tree = ctx.stage_dir("predict") / "tree"
    predict_dataset(ctx.results["finetuned"]["checkpoint"], DataConfig(dataset="folder", root=root, split="all"),
                    tree, device=ctx.device)
    seq, out = Sequence(root), ctx.stage_dir("predict") / "labelled"
    files = [write_labelled(seq.scan_path(i), read_labels(seq.prediction_path(i, tree)), out)
             for i in range(seq.num_scans)]
    write_legend(out, ctx.cfg.taxonomy)
    return {"tree": str(tree), "labelled": str(out), "files": len(files)}


def report_stage(ctx: Context) -> dict[str, Any]:
    """report.json and report.md under ``adapt_report/``: what the predictions and the votes look like."""
    from pc2d.io import write_json, write_text
    from pc2d.taxonomy import get_system

    d = ctx.stage_dir("adapt_report")
    classes = get_system(ctx.cfg.taxonomy).classes
    shares = class_shares(ctx, len(classes))
    votes = vote_statistics(Path(ctx.results["pseudo_label"]["root"]))
    pictures = scan_pictures(ctx, d)
    record = {"target": ctx.cfg.target.root, "taxonomy": ctx.cfg.taxonomy,
              "class_shares": {classes[k]: shares[k] for k in range(1, len(classes))}, **votes,
              "pictures": [p.name for p in pictures], "labelled": ctx.results["predict"]["labelled"]}
    write_json(d / "report.json", record)
    confidence_histogram(votes["confidence_histogram"], d / "confidence.png")
    write_text(d / "report.md", report_markdown(record))
    return {"report": str(d / "report.md"), "seen_share": votes["seen_share"]}


def class_shares(ctx: Context, num_classes: int) -> list[float]:
    """Share of the target's points predicted as each class (ids of the taxonomy)."""
    from pc2d.datasets.folder import Sequence
    from pc2d.datasets.semantickitti import read_labels

    seq, tree = Sequence(ctx.cfg.target.root), ctx.results["predict"]["tree"]
    counts = sum(np.bincount(read_labels(seq.prediction_path(i, tree)), minlength=num_classes)
                 for i in range(seq.num_scans))
    return [float(c) for c in counts / max(int(counts.sum()), 1)]


def vote_statistics(pseudo_root: Path) -> dict[str, Any]:
    """Over every prepared target point: the share some view saw, and the histogram of the vote confidences
    of the seen points (``fusion.confidence``: the winner's share of the scores, or its lead over class 0)."""
    from pc2d.fusion.outputs import load_result

    seen, conf = [], []
    for scene in sorted(p.name for p in (pseudo_root / "scenes").iterdir() if (p / "meta.json").exists()):
        r = load_result(pseudo_root, scene)
        mask = np.asarray(r.seen) > 0
        seen.append(mask)
        conf.append(np.asarray(r.confidence)[mask])
    seen_all, conf_all = np.concatenate(seen), np.concatenate(conf)
    lo = min(0.0, float(conf_all.min(initial=0.0)))
    hist, edges = np.histogram(conf_all, bins=10, range=(lo, 1.0))
    return {"seen_share": float(seen_all.mean()) if len(seen_all) else 0.0, "points": int(len(seen_all)),
            "confidence_histogram": {"edges": [round(float(e), 4) for e in edges], "counts": hist.tolist()}}


def scan_pictures(ctx: Context, out: Path) -> list[Path]:
    """Top views (40 m around the sensor) of the first, middle and last scans coloured by their predictions."""
    from pc2d.datasets.folder import Sequence
    from pc2d.datasets.semantickitti import read_labels
    from pc2d.report.figures import bev_image, colorize, save_png
    from pc2d.taxonomy import get_system

    seq, tree = Sequence(ctx.cfg.target.root), ctx.results["predict"]["tree"]
    palette = get_system(ctx.cfg.taxonomy).palette
    picks = sorted({0, seq.num_scans // 2, seq.num_scans - 1})[:PICTURES]
    paths = []
    for i in picks:
        xyz = seq.points(i)[:, :3]
        ids = read_labels(seq.prediction_path(i, tree), len(xyz)).astype(np.int64)
        near = np.hypot(xyz[:, 0], xyz[:, 1]) < PICTURE_RADIUS
        image = bev_image(xyz[near], colorize(ids[near], palette), resolution=0.1)
        paths.append(save_png(image, out / f"prediction_{seq.frames[i]}.png"))
    return paths


def confidence_histogram(hist: dict[str, list], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    edges = np.asarray(hist["edges"])
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.bar(edges[:-1], hist["counts"], width=np.diff(edges), align="edge", edgecolor="black")
    ax.set_xlabel("vote confidence of the pseudo-label")
    ax.set_ylabel("points seen by some view")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def report_markdown(r: dict[str, Any]) -> str:
    """The report in words, tables and pictures; no ground truth anywhere."""
    shares = "\n".join(f"| {name} | {100 * s:.1f} % |" for name, s in r["class_shares"].items())
    pictures = "\n".join(f"![{p}]({p})" for p in r["pictures"])
    return (f"# pc2d adapt: {r['target']}\n\nLabelled scans ({r['taxonomy']} ids, `classes.txt`): "
            f"`{r['labelled']}`\n\n## Predicted classes (share of all points)\n\n| class | share |\n|---|---|\n"
            f"{shares}\n\n## Pseudo-labels\n\n{100 * r['seen_share']:.1f} % of the {r['points']} prepared points "
            f"were seen by at least one virtual view.\n\n![vote confidence](confidence.png)\n\n"
            f"## Scans coloured by prediction (top view)\n\n{pictures}\n")


def adapt_stages() -> list[Stage]:
    """The method's stages of ``pc2d run``, then prediction and the label-free report."""
    from pc2d.pipeline.experiment import STAGES

    return [*(s for s in STAGES if s.name in METHOD_STAGES),
            Stage("predict", predict_stage, "labels of every target scan, in the scans' own file type"),
            Stage("adapt_report", report_stage, "label-free report")]


def run_adapt(cfg: ExperimentConfig, out: str | Path, device: str | None = None) -> Context:
    """Run (or resume) ``pc2d adapt`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = replace(cfg, device=device or cfg.device)
    return run_stages(adapt_stages(), Context(cfg=cfg, out=out, device=cfg.device))
