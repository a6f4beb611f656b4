"""The rare-class experiment (paper §4.6, Table "rare classes") on the synthetic world, both arms end to end.

A class with 2D labels only (traffic signs: they are in the camera masks, never in the source's 3D labels) is
segmented in a target's point clouds through pseudo-labels:

- **baseline** (the earlier method, stage (a) of the ablation): a 2D model trained from scratch on the camera
  images, applied to rendered views of the target's camera-colourised clouds (car views by default);
- **method**: PC2D pre-training of an RGB model on the source's 3D labels with the rare class removed, then
  fine-tuning on the same camera images with the first backbone stage frozen.

Both arms pseudo-label the target scenes through ``pc2d.fusion`` and are scored against the target's 3D ground
truth in the ``rare`` taxonomy (used for evaluation only). The steps are stages of the pipeline's runner
(``pc2d.pipeline.runner``): each is named by its folder, writes ``<folder>/stage.json`` when it finishes, and a
re-run skips the finished ones. The 2D runs are the models2d trainer's (``pc2d.models2d.train.train_model``).
Output folder::

    <out>/worlds/{source,target,camera}/   simulated datasets (source: nuScenes, target and camera: SemanticKITTI)
    <out>/scenes/{source,source_norare,target}/   prepared, colourised scenes (source_norare: rare class removed)
    <out>/method/{pretrain,finetune}/checkpoint.pt, <out>/baseline/train/checkpoint.pt
    <out>/{baseline,method}/pseudo_labels/     fusion outputs (per scene, and native per-scan label files)
    <out>/{baseline,method}/scores.json        per-arm scores (stage ``score``: <out>/score/stage.json)
    <out>/rare.json                            {"baseline": {"iou": %, "val": {"iou": %}}, "method": ..., ...}

The target's test part gives the reported figures; its validation part (``val``: sequences or scenes of the
target) is where the rare settings are chosen, pseudo-labelled and scored alike.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pc2d.config import load_config
from pc2d.errors import DataError
from pc2d.io import write_json
from pc2d.pipeline.runner import Context, Stage, run_stages
from pc2d.rare.config import RareConfig, WorldConfig

if TYPE_CHECKING:
    from torch.utils.data import Dataset

    from pc2d.models2d.config import Train2DConfig

ARMS = {
    "baseline": "camera-only 2D model (the earlier method)",
    "method": "PC2D pre-training + camera fine-tuning",
}
ARM_MODELS = {"baseline": "baseline/train", "method": "method/finetune"}  # the stage that trains each arm's model


def load_rare_config(config: RareConfig | str | Path, overrides: Iterable[str] = ()) -> RareConfig:
    """A ``RareConfig`` from an instance, a YAML path or a preset name (``rare_tiny``, ``rare_demo``, ``paper``)."""
    if isinstance(config, RareConfig):
        return load_config(RareConfig, [_as_dict(config)], overrides)
    return load_config(RareConfig, [config], overrides, group="rare")


def _as_dict(cfg: Any) -> dict[str, Any]:
    from pc2d.config import to_dict

    return to_dict(cfg)


# ---------------------------------------------------------------- data: worlds and scenes


def simulate_world(world: WorldConfig, out: Path) -> Path:
    """The dataset root of ``world``: its ``root`` if given, else simulated into ``out`` (sequences written
    earlier are skipped)."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    if world.root:
        return Path(world.root)
    return simulate(load_sim_config(world.format, world.preset, [*world.overrides, f"seed={world.seed}"]), out,
                    progress=False)


def prepare_world(cfg: RareConfig, world: WorldConfig, root: Path, out: Path) -> list[Path]:
    """Prepared, camera-colourised scenes of one dataset (finished scenes are skipped)."""
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    fixed = {"dataset": world.format, "root": str(root), "out": str(out), "colourise": True}
    pcfg = load_config(PrepareConfig, [*_preset(cfg.scenes_preset), cfg.scenes, world.scenes, fixed],
                       group="scenes")
    return prepare_dataset(pcfg, progress=False)


def _preset(name: str | None) -> list[str]:
    return [] if name is None else [name]


def rare_raw_ids(dataset: str, taxonomy: str, rare_class: str) -> np.ndarray:
    """Raw ids of ``dataset`` that are the rare class: named like it, or mapped to a ``taxonomy`` class named
    like it (SemanticKITTI 81 traffic-sign, SynLiDAR 23; nuScenes has none: its signs are static.manmade)."""
    from pc2d.taxonomy import get_mapping, get_raw_system, get_system

    raw = get_raw_system(dataset)
    target = np.array([_norm(c) for c in get_system(taxonomy).classes])
    lut = get_mapping(dataset, taxonomy).lut
    names = np.array([_norm(raw.names[int(i)]) for i in raw.ids])
    hit = (names == _norm(rare_class)) | (target[np.maximum(lut[raw.ids], 0)] == _norm(rare_class))
    return raw.ids[hit & (raw.ids != raw.unlabelled_id)]


def _norm(name: str) -> str:
    return name.lower().replace("-", "_").replace(" ", "_")


def remove_rare(scene_dir: Path, out: Path, rare_ids: np.ndarray) -> Path:
    """A copy of a prepared scene whose rare-class points are relabelled "unlabelled" (skipped if finished)."""
    from pc2d.scenes.scene import OPTIONAL, REQUIRED, Scene, is_complete, write_scene
    from pc2d.taxonomy import get_raw_system

    if is_complete(out):
        return out
    scene = Scene.load(scene_dir)
    arrays = {n: np.asarray(scene.array(n)) for n in (*REQUIRED, *OPTIONAL) if scene.has(n)}
    rare = np.isin(arrays["labels"], rare_ids)
    arrays["labels"] = np.where(rare, get_raw_system(scene.dataset).unlabelled_id, arrays["labels"])
    meta = {k: v for k, v in scene.meta.items() if k not in ("num_points", "num_scans", "version")}
    write_scene(out, arrays, {**meta, "removed_raw_ids": [int(i) for i in rare_ids],
                              "removed_points": int(rare.sum())})
    return out


def check_no_rare(scene_dirs: list[Path], taxonomy: str, rare_class: str) -> None:
    """Refuse source scenes whose labels, in ``taxonomy``, still hold the rare class (or its raw ids)."""
    from pc2d.scenes.scene import Scene
    from pc2d.taxonomy import get_mapping, get_system

    classes = [_norm(c) for c in get_system(taxonomy).classes]
    for d in scene_dirs:
        scene = Scene.load(d)
        labels = np.asarray(scene.labels)
        mapped = get_mapping(scene.dataset, taxonomy)(labels, path=scene.root / "labels.npy")
        leak = np.isin(labels, rare_raw_ids(scene.dataset, taxonomy, rare_class)).sum()
        if _norm(rare_class) in classes:
            leak += int((mapped == classes.index(_norm(rare_class))).sum())
        if leak:
            raise DataError(scene.root, f"{leak} source labels are the rare class {rare_class!r}")


# ---------------------------------------------------------------- 2D models


def view_size(cfg: RareConfig) -> dict[str, Any]:
    """Width, height and FOV of the PC2D views; the camera crops and the inference views use the same."""
    from pc2d.pc2d_datasets.config import PC2DConfig

    views = load_config(PC2DConfig, [*_preset(cfg.pc2d_preset), cfg.pc2d], group="pc2d").views
    return {"width": views.width, "height": views.height, "hfov_deg": views.hfov_deg}


def camera_training_set(cfg: RareConfig, root: Path) -> Dataset:
    """The 2D-labelled camera images (the stand-in for Mapillary Vistas) in the experiment's taxonomy, cropped
    to the view size."""
    from pc2d.rare.camera_data import camera_dataset
    from pc2d.rare.config import CameraDataConfig

    size = view_size(cfg)
    fixed = {"root": str(root), "height": size["height"], "width": size["width"]}
    if not cfg.camera.root:  # the simulated camera world: its own format
        fixed["format"] = cfg.camera_world.format
    ccfg = load_config(CameraDataConfig, [_as_dict(cfg.camera), fixed])
    return camera_dataset(ccfg, cfg.taxonomy, train=True, seed=cfg.seed)


def train2d_config(cfg: RareConfig, run: dict[str, Any], taxonomy: str, init: str = "") -> Train2DConfig:
    """The models2d config of one 2D run: ``run`` (Train2DConfig keys) with the experiment's seed unless it names
    one, and the experiment's model, ``taxonomy``, device, start checkpoint and view-sized crops."""
    from pc2d.models2d.config import Train2DConfig

    size = view_size(cfg)
    fixed = {"model": cfg.model, "taxonomy": taxonomy, "device": cfg.device, "init": init,
             "augment": {"crop_height": size["height"], "crop_width": size["width"]}}
    return load_config(Train2DConfig, [{"seed": cfg.seed}, run, fixed])


def train_2d(ctx: Context, stage: str, run: dict[str, Any], data: Dataset, taxonomy: str,
             init: str = "") -> dict[str, Any]:
    """Train one RGB model with the models2d trainer into ``<out>/<stage>/checkpoint.pt`` (an interrupted run
    resumes from its last checkpoint)."""
    from pc2d.models2d.train import train_model
    from pc2d.taxonomy import get_system

    result = train_model(train2d_config(ctx.cfg, run, taxonomy, init), "rgb", data, None, ctx.stage_dir(stage),
                         get_system(taxonomy).num_classes, resume=True)
    return {"checkpoint": str(result.checkpoint), "iterations": result.iteration}


# ---------------------------------------------------------------- pseudo-labels and scores


def arm_fusion_config(cfg: Any, arm: str) -> Any:
    """One arm's fusion settings: the rare experiment's fusion preset, the arm's one RGB member at the view size
    it was trained on, no 3D prior (``fusion.prior_weight``: the arms compare 2D models alone), then the arm's own
    keys."""
    from pc2d.fusion.config import FusionConfig

    fixed = {"placement": view_size(cfg), "taxonomy": cfg.taxonomy, "modalities": [], "prior_weight": 0.0}
    return load_config(FusionConfig, [*_preset(cfg.fusion_preset), fixed, getattr(cfg, arm).fusion], group="fusion")


def pseudo_labels(ctx: Context, arm: str) -> dict[str, Any]:
    """Pseudo-label the target's validation and test scenes with one arm's RGB model into
    ``<out>/<arm>/pseudo_labels``."""
    from pc2d.fusion.run import pseudo_label_scenes
    from pc2d.models2d.checkpoint import load_segmenter
    from pc2d.models2d.ensemble import Ensemble, Member

    cfg = ctx.cfg
    model, _ = load_segmenter(ctx.results[ARM_MODELS[arm]]["checkpoint"])
    ensemble = Ensemble(cfg.taxonomy, [Member("rgb", model.to(ctx.device), 1.0)])
    fcfg = arm_fusion_config(cfg, arm)
    out = ctx.stage_dir(f"{arm}/pseudo_labels")
    val, test = target_parts(ctx)
    return {"root": str(out), "scenes": pseudo_label_scenes(val + test, ensemble, fcfg, out, ctx.device, progress=False)}


def target_parts(ctx: Context) -> tuple[list[Path], list[Path]]:
    """The prepared target scenes of the validation part (sequences or scenes named in ``cfg.val``: where the rare
    settings are chosen) and of the test part (the others, the reported figures: the first ``max_target_scenes``)."""
    from pc2d.scenes.scene import Scene

    scenes = [Path(d) for d in ctx.results["scenes"]["target"]]
    in_val = [Scene.load(d).meta.get("sequence") in set(ctx.cfg.val) for d in scenes]
    test = [d for d, v in zip(scenes, in_val) if not v]
    return [d for d, v in zip(scenes, in_val) if v], test[:ctx.cfg.max_target_scenes or None]


def score(cfg: RareConfig, scenes: list[Path], pseudo_root: Path) -> dict[str, Any]:
    """IoU (%) of the pseudo-labels against the target's 3D ground truth, one confusion matrix over all scenes."""
    from pc2d.fusion import outputs
    from pc2d.metrics import ConfusionMatrix
    from pc2d.scenes.scene import Scene
    from pc2d.taxonomy import get_mapping, get_system

    system = get_system(cfg.taxonomy)
    cm = ConfusionMatrix(system.num_classes)
    for d in scenes:
        scene = Scene.load(d)
        gt = get_mapping(scene.dataset, cfg.taxonomy)(np.asarray(scene.labels), path=scene.root / "labels.npy")
        cm.update(gt, outputs.load_result(pseudo_root, scene.name).label)
    s = cm.scores("semantickitti", system.classes)
    rare = [_norm(c) for c in system.classes].index(_norm(cfg.rare_class))
    return {"iou": _pct(s["iou"][rare]), "miou": _pct(s["miou"]),
            "per_class": {n: _pct(v) for n, v in s["per_class"].items()},
            "gt_points": int(cm.matrix[rare].sum()), "predicted_points": int(cm.matrix[:, rare].sum())}


def _pct(v: float) -> float:
    """Percent, with an absent class (NaN) reported as 0: neither in the ground truth nor predicted."""
    return 0.0 if np.isnan(v) else round(100.0 * float(v), 2)


def table(result: dict[str, Any], rare_class: str) -> str:
    """The paper-style table: one row per arm, the rare class's IoU on the target's pseudo-labels (test part,
    and the validation part where there is one)."""
    labels = {name: f"{name}: {what}" for name, what in ARMS.items()}
    width = max(len(v) for v in labels.values())
    parts = [("IoU", lambda r: r)] + ([("val IoU", lambda r: r["val"])] if result["method"].get("val") else [])
    rows = [f"{rare_class} IoU (%) of the target's pseudo-labels",
            f"{'arm':<{width}}" + "".join(f"  {head:>7}" for head, _ in parts)]
    rows += [f"{labels[name]:<{width}}" + "".join(f"  {get(result[name])['iou']:>7.1f}" for _, get in parts)
             for name in ARMS]
    gains = "".join(f"  {get(result['method'])['iou'] - get(result['baseline'])['iou']:>+7.1f}" for _, get in parts)
    return "\n".join([*rows, f"{'gain':<{width}}{gains}"])


# ---------------------------------------------------------------- the stages


def worlds_stage(ctx: Context) -> dict[str, Any]:
    """The dataset roots: the source, target and camera worlds simulated unless the config names their roots."""
    cfg = ctx.cfg
    roots = {k: simulate_world(getattr(cfg, k), ctx.out / "worlds" / k) for k in ("source", "target")}
    roots["camera"] = Path(cfg.camera.root) if cfg.camera.root else simulate_world(cfg.camera_world,
                                                                                   ctx.out / "worlds" / "camera")
    return {k: str(v) for k, v in roots.items()}


def scenes_stage(ctx: Context) -> dict[str, Any]:
    """Prepared, camera-colourised source and target scenes."""
    roots = ctx.results["worlds"]
    return {k: [str(d) for d in prepare_world(ctx.cfg, getattr(ctx.cfg, k), Path(roots[k]), ctx.out / "scenes" / k)]
            for k in ("source", "target")}


def norare_stage(ctx: Context) -> dict[str, Any]:
    """The source scenes with the rare class relabelled "unlabelled", checked rare-free."""
    cfg = ctx.cfg
    rare_ids = rare_raw_ids(cfg.source.format, cfg.pretrain_taxonomy, cfg.rare_class)
    out = ctx.stage_dir("scenes/source_norare")
    clean = [remove_rare(Path(d), out / Path(d).name, rare_ids) for d in ctx.results["scenes"]["source"]]
    check_no_rare(clean, cfg.pretrain_taxonomy, cfg.rare_class)
    return {"scenes": [str(d) for d in clean], "removed_raw_ids": [int(i) for i in rare_ids]}


def pretrain_stage(ctx: Context) -> dict[str, Any]:
    """PC2D pre-training of an RGB model on the source's rare-free 3D labels, from ``cfg.model`` (from scratch,
    or from an ImageNet backbone with ``backbone_pretrained``)."""
    from pc2d.pc2d_datasets.config import PC2DConfig
    from pc2d.pc2d_datasets.dataset import PC2DDataset

    cfg = ctx.cfg
    pcfg = load_config(PC2DConfig, [*_preset(cfg.pc2d_preset), cfg.pc2d], group="pc2d")
    scenes = [Path(d) for d in ctx.results["scenes/source_norare"]["scenes"]]
    views = PC2DDataset(scenes, "rgb", cfg.pretrain_taxonomy, pcfg, "train", cfg.seed, ctx.device)
    return train_2d(ctx, "method/pretrain", cfg.pretrain, views, cfg.pretrain_taxonomy)


def finetune_stage(ctx: Context) -> dict[str, Any]:
    """The pre-trained model fine-tuned on the camera images (new head for the experiment's taxonomy)."""
    cameras = camera_training_set(ctx.cfg, Path(ctx.results["worlds"]["camera"]))
    return train_2d(ctx, "method/finetune", ctx.cfg.finetune, cameras, ctx.cfg.taxonomy,
                    init=ctx.results["method/pretrain"]["checkpoint"])


def baseline_stage(ctx: Context) -> dict[str, Any]:
    """The camera-only 2D model, trained from ``cfg.model`` on the camera images."""
    cameras = camera_training_set(ctx.cfg, Path(ctx.results["worlds"]["camera"]))
    return train_2d(ctx, "baseline/train", ctx.cfg.baseline_train, cameras, ctx.cfg.taxonomy)


def score_stage(ctx: Context) -> dict[str, Any]:
    """Each arm's pseudo-labels scored against the target's 3D ground truth, the test part and (under ``val``) the
    validation part apart; writes ``<out>/<arm>/scores.json``."""
    result = {}
    val, test = target_parts(ctx)
    for arm in ARMS:
        root = Path(ctx.results[f"{arm}/pseudo_labels"]["root"])
        result[arm] = {**score(ctx.cfg, test, root), "val": score(ctx.cfg, val, root) if val else None,
                       "iterations": ctx.results[ARM_MODELS[arm]]["iterations"]}
        write_json(ctx.out / arm / "scores.json", result[arm])
    return result


STAGES = [
    Stage("worlds", worlds_stage, "simulate the source, target and camera worlds"),
    Stage("scenes", scenes_stage, "prepare the source and target scenes (camera colours)"),
    Stage("scenes/source_norare", norare_stage, "remove the rare class from the source"),
    Stage("method/pretrain", pretrain_stage, "method: PC2D pre-training"),
    Stage("method/finetune", finetune_stage, "method: camera fine-tuning (first stage frozen)"),
    Stage("baseline/train", baseline_stage, "baseline: camera-only training"),
    *[Stage(f"{arm}/pseudo_labels", partial(pseudo_labels, arm=arm), f"{arm}: pseudo-labels") for arm in ARMS],
    Stage("score", score_stage, "rare-class IoU of each arm"),
]


def run_rare(config: RareConfig | str | Path, out: str | Path, overrides: Iterable[str] = (),
             echo: Any = print) -> dict[str, Any]:
    """Run (or resume) both arms (on the synthetic world, or on the real datasets whose roots the config names);
    prints the table through ``echo``; writes ``<out>/rare.json`` and returns the same dict.

    ``config``: a ``RareConfig``, a YAML path or a preset name (``rare_tiny``, ``rare_demo``, ``paper``);
    ``overrides``: ``key=value`` strings on top of it. Stages that finished under ``out`` are skipped.
    """
    cfg = load_rare_config(config, overrides)
    out = Path(out)
    ctx = run_stages(STAGES, Context(cfg=cfg, out=out, device=cfg.device))
    val, test = target_parts(ctx)
    result = {**ctx.results["score"], "class": cfg.rare_class, "taxonomy": cfg.taxonomy,
              "target_scenes": [d.name for d in test], "val_scenes": [d.name for d in val],
              "timings_s": {k: round(v, 2) for k, v in ctx.timings.items()},
              "cpu_s": {k: round(v, 2) for k, v in ctx.cpu_timings.items()}}
    write_json(out / "rare.json", result)
    echo(table(result, cfg.rare_class))
    return result
