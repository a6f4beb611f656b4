"""The stages of an experiment (``pc2d run`` / ``pc2d demo``): the method of the paper and its baselines.

simulate -> prepare -> source_only -> train_2d -> pseudo_label -> finetuned -> self_training -> oracle ->
score_<model> -> evaluate -> report (the source model comes before the pseudo-labels, which may take it as a
prior; each model is scored by its own stage once it is trained, and ``evaluate`` gathers the scores). Each stage
names the stages it reads (``needs``); with ``jobs=2`` the independent ones run side by side (e.g. the source
model and the baselines beside the 2D ensemble and the pseudo-labels). Each stage calls the stage packages'
Python API and writes under ``<out>/<stage>/``; the runner (``pipeline.runner``) skips stages that finished
earlier.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from pc2d.config import load_config
from pc2d.pipeline.config import DataSpec, ExperimentConfig
from pc2d.pipeline.layout import data_root, fusion_config, scenes_dir, train2d_config, train3d_config, units
from pc2d.pipeline.runner import Context, Stage, run_stages


# ---------------------------------------------------------------------------------------------- data stages
def simulate_stage(ctx: Context) -> dict[str, Any]:
    """Write the synthetic source and target datasets (roles whose root is not given)."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    written = {}
    for role in ("source", "target"):
        spec: DataSpec = getattr(ctx.cfg, role)
        if spec.root:
            continue
        cfg = load_sim_config(spec.dataset, spec.simulate.presets or ["demo"],
                              [f"seed={ctx.cfg.seed + (role == 'target')}", *spec.simulate.overrides])
        written[role] = str(simulate(cfg, data_root(ctx, role), force=ctx.forced("simulate")))
    return written


def prepare_stage(ctx: Context) -> dict[str, Any]:
    """Register the source scans (all used for training) and the target training scans into scenes."""
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    result = {}
    for role in ("source", "target"):
        spec: DataSpec = getattr(ctx.cfg, role)
        seqs, split = units(spec, "train")
        cfg = load_config(PrepareConfig, [*ctx.cfg.prepare.presets, {
            "dataset": spec.dataset, "root": str(data_root(ctx, role)), "out": str(scenes_dir(ctx, role)),
            "split": split, "sequences": seqs}], ctx.cfg.prepare.overrides, group="scenes")
        result[role] = [str(p) for p in prepare_dataset(cfg, force=ctx.forced("prepare"))]
    return result


# ------------------------------------------------------------------------------------------- method stages
def trained_modalities(ctx: Context) -> list[str]:
    """The 2D members to train: ``models2d.modalities``, less those the fusion leaves out of the vote where it
    names the voters (``fusion.modalities``): a member that does not vote would cost its training for nothing."""
    voting = fusion_config(ctx).modalities
    return [m for m in ctx.cfg.models2d.modalities if not voting or m in voting]


def train_2d_stage(ctx: Context) -> dict[str, Any]:
    """One 2D model per trained modality on PC2D views of the source scenes; writes the ensemble file."""
    from pc2d.models2d.checkpoint import read_checkpoint
    from pc2d.models2d.ensemble import MemberSpec, read_ensemble_file
    from pc2d.models2d.train import train_ensemble

    spec = ctx.cfg.models2d
    cfg = train2d_config(ctx)
    members = [MemberSpec(modality=m, model=spec.model or cfg.model.name) for m in trained_modalities(ctx)]
    path = train_ensemble(cfg, members, scenes_dir(ctx, "source"), ctx.stage_dir("train_2d"), resume=True,
                          force=ctx.forced("train_2d"))  # an interrupted member continues where it stopped
    vals = {m.modality: read_checkpoint(Path(path).parent / m.checkpoint)["meta"].get("val")
            for m in read_ensemble_file(path)[1]}
    return {"ensemble": str(path), "source_val_miou": {m: v and v["miou"] for m, v in vals.items()}}


def pseudo_label_stage(ctx: Context) -> dict[str, Any]:
    """Render the target scenes, run the ensemble, back-project and vote (with the source model as the prior
    where ``fusion.prior_weight`` asks for one); native pseudo-labels per scan."""
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.models2d.ensemble import load_ensemble

    ensemble = load_ensemble(ctx.results["train_2d"]["ensemble"], ctx.device)
    out = ctx.stage_dir("pseudo_label")
    cfg = fusion_config(ctx)
    if cfg.prior_weight > 0 and not cfg.prior_checkpoint:
        cfg = replace(cfg, prior_checkpoint=ctx.results["source_only"]["checkpoint"])
    if train3d_config(ctx, "target", ctx.out / "finetuned").data.pseudo_target == "distribution":
        cfg = replace(cfg, write_distributions=True)  # what the fine-tuning trains on
    done = pseudo_label_scenes(find_scenes(scenes_dir(ctx, "target")), ensemble, cfg, out,
                               device=ctx.device, force=ctx.forced("pseudo_label"))
    return {"root": str(out), "scenes": done}


def resume_3d(ctx: Context, stage: str, cfg: Any) -> bool:
    """Whether a 3D stage continues the run its folder holds: one that was interrupted (``last.pt``) resumes where
    it stopped, if it has the network and data of ``cfg`` (``train_3d`` refuses another, naming what changed);
    with ``--force`` the old run is removed and training starts over."""
    from pc2d.rerun import remove

    out = Path(cfg.out)
    if ctx.forced(stage):
        for name in ("last.pt", "model.pt", "train_log.jsonl", "tb"):
            remove(out / name)
        return False
    return (out / "last.pt").exists()


def _train_3d_stage(ctx: Context, stage: str, cfg: Any) -> dict[str, Any]:
    from pc2d.models3d.train import train_3d

    return {"checkpoint": str(train_3d(cfg, resume=resume_3d(ctx, stage, cfg)))}


def source_only_stage(ctx: Context) -> dict[str, Any]:
    """Pre-train the MinkUNet on the labelled source scans."""
    return _train_3d_stage(ctx, "source_only", train3d_config(ctx, "source", ctx.stage_dir("source_only")))


def finetuned_stage(ctx: Context) -> dict[str, Any]:
    """Fine-tune the source model on the target pseudo-labels (the method)."""
    cfg = train3d_config(ctx, "target", ctx.stage_dir("finetuned"), labels=ctx.results["pseudo_label"]["root"],
                         init=ctx.results["source_only"]["checkpoint"], mix_source=True)
    return _train_3d_stage(ctx, "finetuned", cfg)


def self_training_stage(ctx: Context) -> dict[str, Any]:
    """Peer baseline: fine-tune the source model on its own confident target predictions."""
    from pc2d.models3d.self_train import self_labels_dir, self_train

    cfg = train3d_config(ctx, "target", ctx.stage_dir("self_training"),
                         init=ctx.results["source_only"]["checkpoint"], mix_source=True)
    checkpoint = self_train(cfg, resume=resume_3d(ctx, "self_training", cfg))
    return {"checkpoint": str(checkpoint), "labels": str(self_labels_dir(cfg))}


def oracle_stage(ctx: Context) -> dict[str, Any]:
    """Upper bound on the method's schedule: the source model fine-tuned on the target's own labels of the
    training scans, for as many iterations as the method gets."""
    cfg = train3d_config(ctx, "target", ctx.stage_dir("oracle"), init=ctx.results["source_only"]["checkpoint"])
    return _train_3d_stage(ctx, "oracle", cfg)


def oracle_scratch_stage(ctx: Context) -> dict[str, Any]:
    """Second upper bound: trained from scratch on the target's labelled training scans (pre-training length)."""
    return _train_3d_stage(ctx, "oracle_scratch", train3d_config(ctx, "target", ctx.stage_dir("oracle_scratch")))


# ----------------------------------------------------------------------------------------- scoring stages
MODEL_METHODS = ("source_only", "self_training", "finetuned", "oracle", "oracle_scratch")


def _score(ctx: Context, pred: Path, which: str) -> dict[str, Any]:
    """Score a prediction tree on the train, val or test part of the target (SemanticKITTI's ignore rule), with
    its confusion matrix (rows: ground truth, columns: prediction, class 0 first)."""
    from pc2d.datasets.evaluate import evaluate

    spec: DataSpec = ctx.cfg.target
    rec = evaluate(spec.dataset, data_root(ctx, "target"), pred, ctx.cfg.taxonomy,
                   units(spec, which)[0] or None).report("semantickitti")
    return {"miou": rec["miou"], "iou": rec["iou"], "acc": rec["acc"], "units": rec["units"],
            "num_scans": rec["num_scans"], "confusion": rec["confusion"]}


def score_name(method: str) -> str:
    """The stage that scores ``method``'s 3D model."""
    return f"score_{method}"


def _predict(ctx: Context, method: str, which: str) -> Path:
    """Predict the ``which`` part of the target with ``method``'s 3D model (native prediction tree, in the
    folder of the stage that scores the model)."""
    from pc2d.models3d.config import DataConfig
    from pc2d.models3d.predict import predict_dataset

    spec: DataSpec = ctx.cfg.target
    seqs, split = units(spec, which)
    pred = ctx.stage_dir(score_name(method)) / which
    data = DataConfig(dataset=spec.dataset, root=str(data_root(ctx, "target")), split=split, sequences=seqs)
    predict_dataset(ctx.results[method]["checkpoint"], data, pred, device=ctx.device,
                    force=ctx.forced(score_name(method)))
    return pred


def has_part(spec: DataSpec, which: str) -> bool:
    return bool(getattr(spec, which) or getattr(spec, f"{which}_split"))


def score_model_stage(ctx: Context, method: str) -> dict[str, Any]:
    """Score one 3D model, as soon as it is trained, on the target's validation part (where settings are chosen)
    and, once, on its test part (the reported figures). Nothing that trains or selects reads these stages."""
    val = _score(ctx, _predict(ctx, method, "val"), "val") if has_part(ctx.cfg.target, "val") else None
    return {"val": val, "test": _score(ctx, _predict(ctx, method, "test"), "test")}


def evaluate_stage(ctx: Context) -> dict[str, Any]:
    """Gather the models' scores, and score the pseudo-labels on the target training scans beside the
    self-training baseline's own labels of the same scans (its source model's predictions, before its
    selection)."""
    from pc2d.taxonomy import get_system

    scores = {m: ctx.results[score_name(m)] for m in ctx.cfg.methods if m in MODEL_METHODS}
    train: dict[str, Any] = {}
    if "pseudo_labels" in ctx.cfg.methods:
        train["pseudo_labels"] = _score(ctx, Path(ctx.results["pseudo_label"]["root"]), "train")
    if "self_training" in ctx.cfg.methods:
        train["self_training_labels"] = _score(ctx, Path(ctx.results["self_training"]["labels"]), "train")
    methods = {m: (train["pseudo_labels"] if m == "pseudo_labels" else scores[m]["test"]) for m in ctx.cfg.methods}
    val = {m: r["val"] for m, r in scores.items() if r["val"] is not None}
    return {"classes": get_system(ctx.cfg.taxonomy).classes[1:], "methods": methods, "val": val, "train": train}


def report_stage(ctx: Context) -> dict[str, Any]:
    """summary.json, the results table and the Markdown report with figures."""
    from pc2d.report.experiment import write_report

    return write_report(ctx)


# needs: the stages whose outputs each one reads, so that ``jobs > 1`` runs the independent ones side by side;
# cores=1: the 3D trainings and predictions keep one core busy (spconv's loop runs on one thread)
STAGES = [
    Stage("simulate", simulate_stage, "synthetic source and target datasets", needs=()),
    Stage("prepare", prepare_stage, "registered scenes", needs=("simulate",)),
    Stage("source_only", source_only_stage, "3D source pre-training", needs=("simulate",), cores=1),
    Stage("train_2d", train_2d_stage, "2D ensemble on PC2D views of the source", needs=("prepare",)),
    Stage("pseudo_label", pseudo_label_stage, "multi-view pseudo-labels of the target",
          needs=("prepare", "source_only", "train_2d")),
    Stage("finetuned", finetuned_stage, "3D fine-tuning on pseudo-labels", needs=("source_only", "pseudo_label"),
          cores=1),
    Stage("self_training", self_training_stage, "self-training baseline", needs=("source_only",), cores=1),
    Stage("oracle", oracle_stage, "target-supervised oracle (the method's schedule)", needs=("source_only",),
          cores=1),
    Stage("oracle_scratch", oracle_scratch_stage, "target-supervised oracle from scratch", needs=("simulate",),
          cores=1),
    # after every training: a free core takes the longest work first, the short scorings fill the end
    *(Stage(score_name(m), partial(score_model_stage, method=m), f"{m} scored on the target", needs=(m,), cores=1)
      for m in MODEL_METHODS),
    Stage("evaluate", evaluate_stage, "scores of every method on the target",
          needs=("pseudo_label", "self_training", *map(score_name, MODEL_METHODS)), cores=1),
    Stage("report", report_stage, "summary.json and report.md"),
]


def needed_stages(cfg: ExperimentConfig) -> list[Stage]:
    """The stages the configured methods need (e.g. no oracle training when the oracle is not asked for)."""
    need = set(cfg.methods)
    labels = bool(need & {"finetuned", "pseudo_labels"})
    prior = labels and fusion_config(Context(cfg=cfg, out=Path())).prior_weight > 0  # the source model as a prior
    if need & {"self_training", "finetuned", "oracle"} or prior:
        need.add("source_only")
    skip = {m for m in MODEL_METHODS if m not in need}
    skip |= set(map(score_name, skip))
    if not labels:
        skip |= {"train_2d", "pseudo_label"}
    return [s for s in STAGES if s.name not in skip]


def run_experiment(cfg: ExperimentConfig, out: str | Path, force: list[str] = (), device: str | None = None,
                   jobs: int = 1) -> Context:
    """Run (or resume) the whole experiment into ``out``, up to ``jobs`` independent stages at a time."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = replace(cfg, device=device or cfg.device)
    ctx = Context(cfg=cfg, out=out, device=cfg.device)
    if jobs > 1:
        from pc2d.pipeline.parallel import run_side_by_side

        return run_side_by_side(needed_stages(cfg), ctx, force, jobs)
    return run_stages(needed_stages(cfg), ctx, force)
