"""The paper's ablation (Table "ablation"): pseudo-label mIoU on the target training scans, adding one ingredient
of the method at a time.

(a) base, the earlier method [Caunes IV24]: a 2D model trained on the source's camera images (or a given one: a
    pc2d checkpoint, or a transformers Cityscapes model mapped to the taxonomy), applied to car views of the
    target rendered in camera colours (the target scenes colourised from their own cameras) or in intensity;
(b) + PC2D: a 2D model trained on PC2D views (one modality), still car views only, no occlusion test;
(c) + OCL: the occlusion test of the experiment's fusion config (mesh depth maps by default);
(d) + VCP: the four pose families (car, conic, top, bottom) instead of car views only;
(e) + MMods: the ensemble of every modality (the full method).

Every stage uses the same total number of inference views per scene. The PC2D models of (b)-(e) are those of
the experiment's ``train_2d`` stage (trained on views of all four families); the stages differ in what the
pseudo-labelling does with them. Results go to ``<out>/ablation/ablation.json`` and a printed table.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

from pc2d.config import load_config
from pc2d.errors import DataError
from pc2d.io import write_json
from pc2d.pipeline.config import ExperimentConfig
from pc2d.pipeline.experiment import STAGES
from pc2d.pipeline.layout import data_root, fusion_config, scenes_dir, train2d_config, units
from pc2d.pipeline.runner import Context, Stage, run_stages

if TYPE_CHECKING:
    from torch import nn

TITLES = {"a": "(a) base: camera-image model, car views", "b": "(b) + PC2D", "c": "(c) + OCL",
          "d": "(d) + VCP", "e": "(e) + MMods"}


def _total_views(ctx: Context) -> int:
    return int(sum(fusion_config(ctx).counts.values()))


def stage_fusion_overrides(ctx: Context, stage: str) -> list[str]:
    """Fusion overrides that switch the ingredients of one ablation stage."""
    car_only = [f"counts={{car: {_total_views(ctx)}, conic: 0, top: 0, bottom: 0}}"]
    # each stage chooses its own members (e: every modality); the paper's ablation measures the 2D vote alone, so
    # no 3D prior (fusion.prior_weight, beyond the paper) even where the experiment's fusion has one
    own = ["modalities=[]", "prior_weight=0"]
    return own + {"a": car_only + ["occlusion=none"], "b": car_only + ["occlusion=none"], "c": car_only,
                  "d": [], "e": []}[stage]


def camera_model(ctx: Context) -> Path:
    """Stage (a)'s pc2d checkpoint: ``ablation.camera_model`` when given (a camera-image model from elsewhere), else
    trained on the source dataset's camera images and their 2D masks with the experiment's 2D settings (the
    models2d trainer and its augmentation, as the PC2D models of (b)-(e))."""
    if ctx.cfg.ablation.camera_model:
        path = Path(ctx.cfg.ablation.camera_model)
        if not path.is_file():
            raise DataError(path, "ablation.camera_model: no such 2D checkpoint (a transformers model, hub id or "
                                  "save_pretrained folder, needs ablation.camera_classes, e.g. cityscapes)")
        return path
    from pc2d.models2d.train import train_model
    from pc2d.rare.camera_data import camera_dataset
    from pc2d.rare.config import CameraDataConfig
    from pc2d.taxonomy import get_system

    m2d = train2d_config(ctx)
    size = fusion_config(ctx).placement
    # images cropped to the inference view size, as rendered views are; the trainer resizes, crops and flips
    cam = CameraDataConfig(format=ctx.cfg.source.dataset, root=str(data_root(ctx, "source")),
                           height=int(size.get("height", 256)), width=int(size.get("width", 512)),
                           scale_max=1.0, flip=False, repeats=200)
    data = camera_dataset(cam, ctx.cfg.taxonomy, train=True, seed=ctx.cfg.seed)
    run = replace(m2d, iterations=ctx.cfg.ablation.camera_model_iterations or m2d.iterations)
    out = ctx.stage_dir("ablation") / "a_camera_model"
    return train_model(run, "rgb", data, None, out, get_system(ctx.cfg.taxonomy).num_classes, resume=True,
                       force=ctx.forced("ablation")).checkpoint


def camera_segmenter(ctx: Context) -> nn.Module:
    """Stage (a)'s 2D model in the taxonomy: a transformers model in ``ablation.camera_classes`` whose
    probabilities are summed into the taxonomy's classes, else the pc2d checkpoint of ``camera_model``."""
    spec = ctx.cfg.ablation
    if spec.camera_classes:
        from pc2d.models2d.mapped import load_mapped_segmenter

        return load_mapped_segmenter(spec.camera_model, spec.camera_classes, ctx.cfg.taxonomy)
    from pc2d.models2d.checkpoint import load_segmenter

    return load_segmenter(camera_model(ctx))[0]


def rgb_target_scenes(ctx: Context) -> Path:
    """Target training scenes with camera colours (stage (a) with ``camera_render=rgb`` renders them)."""
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    spec = ctx.cfg.target
    seqs, split = units(spec, "train")
    out = ctx.stage_dir("ablation") / "scenes_rgb"
    cfg = load_config(PrepareConfig, [*ctx.cfg.prepare.presets, {
        "dataset": spec.dataset, "root": str(data_root(ctx, "target")), "out": str(out), "split": split,
        "sequences": seqs, "colourise": True}], ctx.cfg.prepare.overrides, group="scenes")
    prepare_dataset(cfg)
    return out


def scene_scans(scene_dirs: list[Path]) -> set[tuple[str, str]]:
    """The (group, frame) scans that prepared scenes were made of."""
    from pc2d.scenes.scene import Scene

    scenes = [Scene.load(d) for d in scene_dirs]
    return {(scene.meta["sequence"], frame) for scene in scenes for frame in scene.scans}


def ablation_stage(ctx: Context) -> dict[str, Any]:
    """Pseudo-label the target training scenes once per ablation stage and score each."""
    from pc2d.datasets.evaluate import evaluate
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.models2d.ensemble import Ensemble, Member, load_ensemble

    full = load_ensemble(ctx.results["train_2d"]["ensemble"], ctx.device)
    single = [m for m in full.members if m.modality == ctx.cfg.ablation.modality] or full.members[:1]
    spec = ctx.cfg.target
    train_units, _ = units(spec, "train")
    first = ctx.cfg.ablation.max_scenes or None
    rows: dict[str, Any] = {}
    for stage in ctx.cfg.ablation.stages:
        scenes = scenes_dir(ctx, "target")
        if stage == "a":  # the member's modality is what fusion renders: camera colours or grey intensity
            render = ctx.cfg.ablation.camera_render
            ensemble = Ensemble(full.taxonomy, [Member(render, camera_segmenter(ctx).to(ctx.device), 1.0)])
            scenes = rgb_target_scenes(ctx) if render == "rgb" else scenes
        else:
            ensemble = Ensemble(full.taxonomy, full.members if stage == "e" else single)
        chosen = find_scenes(scenes)[:first]
        out = ctx.stage_dir("ablation") / stage
        pseudo_label_scenes(chosen, ensemble, fusion_config(ctx, stage_fusion_overrides(ctx, stage)), out,
                            device=ctx.device)
        rec = evaluate(spec.dataset, data_root(ctx, "target"), out, ctx.cfg.taxonomy, train_units or None,
                       progress=False, only=scene_scans(chosen) if first else None).report("semantickitti")
        rows[stage] = {"title": TITLES[stage], "miou": rec["miou"], "iou": rec["iou"], "num_scans": rec["num_scans"]}
    return {"stages": rows}


def print_table(rows: dict[str, Any]) -> None:
    t = Table(title="Ablation: pseudo-label mIoU (%) on the target training scans")
    t.add_column("stage")
    t.add_column("mIoU", justify="right")
    for r in rows.values():
        t.add_row(r["title"], "-" if r["miou"] is None else f"{r['miou']:.1f}")
    Console().print(t)


def run_ablation(cfg: ExperimentConfig, out: str | Path, device: str | None = None) -> dict[str, Any]:
    """Run (or resume) the data and 2D stages of the experiment, then the ablation; prints the table."""
    out = Path(out)
    ctx = Context(cfg=cfg, out=out, device=device or cfg.device)
    shared = [s for s in STAGES if s.name in ("simulate", "prepare", "train_2d")]
    run_stages([*shared, Stage("ablation", ablation_stage, "pseudo-labels per ablation stage")], ctx)
    rows = ctx.results["ablation"]["stages"]
    write_json(out / "ablation" / "ablation.json", rows)
    print_table(rows)
    return rows
