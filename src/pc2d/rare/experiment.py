"""The rare-class experiment (paper §4.6, Table "rare classes") on the synthetic world, both arms end to end.

A class with 2D labels only (traffic signs: they are in the camera masks, never in the source's 3D labels) is
segmented in a target's point clouds through pseudo-labels:

- **baseline** (the earlier method, stage (a) of the ablation): a 2D model trained from scratch on the camera
  images, applied to rendered views of the target's camera-colourised clouds (car views by default);
- **method**: PC2D pre-training of an RGB model on the source's 3D labels with the rare class removed, then
  fine-tuning on the same camera images with the first backbone stage frozen.

Both arms pseudo-label the target scenes through ``pc2d.fusion`` and are scored against the target's 3D ground
truth in the ``rare`` taxonomy (used for evaluation only). Output folder::

    <out>/worlds/{source,target,camera}/   simulated datasets (source: nuScenes, target and camera: SemanticKITTI)
    <out>/scenes/{source,source_norare,target}/   prepared, colourised scenes (source_norare: rare class removed)
    <out>/method/{pretrain,finetune}/checkpoint.pt, <out>/baseline/train/checkpoint.pt
    <out>/{baseline,method}/pseudo_labels/     fusion outputs (per scene, and native per-scan label files)
    <out>/{baseline,method}/scores.json        per-arm scores
    <out>/rare.json                            {"baseline": {"iou": %}, "method": {"iou": %}, ...}

Every step skips work that is already on disk, so an interrupted run resumes.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pc2d.config import load_config
from pc2d.errors import DataError
from pc2d.io import write_json
from pc2d.rare.config import ArmConfig, RareConfig, WorldConfig

ARMS = {
    "baseline": "camera-only 2D model (the earlier method)",
    "method": "PC2D pre-training + camera fine-tuning",
}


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
    """The dataset root of ``world``: its ``root`` if given, else simulated into ``out`` once (marker
    ``simulated.json``)."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    if world.root:
        return Path(world.root)
    marker = out / "simulated.json"
    if not marker.exists():
        cfg = load_sim_config(world.format, world.preset, [*world.overrides, f"seed={world.seed}"])
        simulate(cfg, out, progress=False)
        write_json(marker, {"format": world.format, "preset": world.preset, "seed": world.seed})
    return out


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


def camera_training_set(cfg: RareConfig, root: Path, size: dict[str, Any]):
    """The 2D-labelled camera images (the stand-in for Mapillary Vistas) in the experiment's taxonomy."""
    from pc2d.rare.camera_data import camera_dataset
    from pc2d.rare.config import CameraDataConfig

    fixed = {"root": str(root), "height": size["height"], "width": size["width"]}
    if not cfg.camera.root:  # the simulated camera world: its own format
        fixed["format"] = cfg.camera_world.format
    ccfg = load_config(CameraDataConfig, [_as_dict(cfg.camera), fixed])
    return camera_dataset(ccfg, cfg.taxonomy, train=True, seed=cfg.seed)


def pretrain(cfg: RareConfig, source_scenes: list[Path], out: Path) -> Path:
    """PC2D pre-training of an RGB model on the source's (rare-free) 3D labels, from ``cfg.model`` (from scratch,
    or from an ImageNet backbone with ``backbone_pretrained``)."""
    from pc2d.pc2d_datasets.config import PC2DConfig
    from pc2d.pc2d_datasets.dataset import PC2DDataset
    from pc2d.rare.finetune import finetune
    from pc2d.taxonomy import get_system

    ckpt = out / "checkpoint.pt"
    if ckpt.exists():
        return ckpt
    pcfg = load_config(PC2DConfig, [*_preset(cfg.pc2d_preset), cfg.pc2d], group="pc2d")
    views = PC2DDataset(source_scenes, "rgb", cfg.pretrain_taxonomy, pcfg, "train", cfg.seed, cfg.device)
    return finetune(views, cfg.pretrain, get_system(cfg.pretrain_taxonomy).num_classes, ckpt,
                    model_cfg=cfg.model, meta=_meta(cfg, cfg.pretrain_taxonomy, "pc2d-pretrain"), device=cfg.device)


def _meta(cfg: RareConfig, taxonomy: str, stage: str) -> dict[str, Any]:
    return {"taxonomy": taxonomy, "modality": "rgb", "model": cfg.model.get("name", "segformer-b0"), "stage": stage}


# ---------------------------------------------------------------- pseudo-labels and scores


def pseudo_label_arm(cfg: RareConfig, arm: ArmConfig, checkpoint: Path, target_scenes: list[Path], out: Path,
                     size: dict[str, Any]) -> dict[str, Any]:
    """Pseudo-label the target scenes with one RGB model and score them in ``cfg.taxonomy`` (IoU in %)."""
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.run import pseudo_label_scenes
    from pc2d.models2d.checkpoint import load_segmenter
    from pc2d.models2d.ensemble import Ensemble, Member

    model, _ = load_segmenter(checkpoint)
    ensemble = Ensemble(cfg.taxonomy, [Member("rgb", model.to(cfg.device), 1.0)])
    fixed = {"placement": size, "taxonomy": cfg.taxonomy}
    fcfg = load_config(FusionConfig, [*_preset(cfg.fusion_preset), fixed, arm.fusion], group="fusion")
    pseudo_label_scenes(target_scenes, ensemble, fcfg, out, cfg.device, progress=False)
    return score(cfg, target_scenes, out)


def score(cfg: RareConfig, target_scenes: list[Path], pseudo_root: Path) -> dict[str, Any]:
    """IoU (%) of the pseudo-labels against the target's 3D ground truth, one confusion matrix over all scenes."""
    from pc2d.fusion import outputs
    from pc2d.metrics import ConfusionMatrix
    from pc2d.scenes.scene import Scene
    from pc2d.taxonomy import get_mapping, get_system

    system = get_system(cfg.taxonomy)
    cm = ConfusionMatrix(system.num_classes)
    for d in target_scenes:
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
    """The paper-style table: one row per arm, the rare class's IoU on the target's pseudo-labels."""
    labels = {name: f"{name}: {what}" for name, what in ARMS.items()}
    width = max(len(v) for v in labels.values())
    gain = result["method"]["iou"] - result["baseline"]["iou"]
    rows = [f"{rare_class} IoU (%) of the target's pseudo-labels", f"{'arm':<{width}}  {'IoU':>6}"]
    rows += [f"{labels[name]:<{width}}  {result[name]['iou']:>6.1f}" for name in ARMS]
    return "\n".join([*rows, f"{'gain':<{width}}  {gain:>+6.1f}"])


# ---------------------------------------------------------------- the experiment


def run_rare(config: RareConfig | str | Path, out: str | Path, overrides: Iterable[str] = (),
             echo: Any = print) -> dict[str, Any]:
    """Run both arms (on the synthetic world, or on the real datasets whose roots the config names); prints
    progress through ``echo``, then the table; writes ``<out>/rare.json`` and returns the same dict.

    ``config``: a ``RareConfig``, a YAML path or a preset name (``rare_tiny``, ``rare_demo``, ``paper``);
    ``overrides``: ``key=value`` strings on top of it. Finished steps found under ``out`` are skipped.
    """
    import torch

    from pc2d.models2d.checkpoint import read_checkpoint
    from pc2d.rare.finetune import finetune
    from pc2d.taxonomy import get_system

    cfg = load_rare_config(config, overrides)
    out = Path(out)
    torch.manual_seed(cfg.seed)
    timings: dict[str, float] = {}

    def step(name: str, fn, *args):
        echo(f"[rare] {name} ...")
        t0 = time.perf_counter()
        value = fn(*args)
        timings[name] = round(time.perf_counter() - t0, 2)
        echo(f"[rare] {name}: {timings[name]:.1f} s")
        return value

    worlds = {k: step(f"simulate {k}", simulate_world, getattr(cfg, k), out / "worlds" / k)
              for k in ("source", "target")}
    camera_root = Path(cfg.camera.root) if cfg.camera.root else step(
        "simulate camera images", simulate_world, cfg.camera_world, out / "worlds" / "camera")
    source = step("prepare source", prepare_world, cfg, cfg.source, worlds["source"], out / "scenes" / "source")
    target = step("prepare target", prepare_world, cfg, cfg.target, worlds["target"], out / "scenes" / "target")
    target = target[: cfg.max_target_scenes] if cfg.max_target_scenes else target
    rare_ids = rare_raw_ids(cfg.source.format, cfg.pretrain_taxonomy, cfg.rare_class)
    clean = [remove_rare(d, out / "scenes" / "source_norare" / d.name, rare_ids) for d in source]
    check_no_rare(clean, cfg.pretrain_taxonomy, cfg.rare_class)

    size = view_size(cfg)
    cameras = camera_training_set(cfg, camera_root, size)
    num_classes = get_system(cfg.taxonomy).num_classes
    pre = step("method: PC2D pre-training", pretrain, cfg, clean, out / "method" / "pretrain")
    checkpoints = {
        "method": step("method: camera fine-tuning (first stage frozen)", finetune, cameras, cfg.finetune,
                       num_classes, out / "method" / "finetune" / "checkpoint.pt", pre, None,
                       _meta(cfg, cfg.taxonomy, "camera-finetune"), cfg.device),
        "baseline": step("baseline: camera-only training", finetune, cameras, cfg.baseline_train, num_classes,
                         out / "baseline" / "train" / "checkpoint.pt", None, cfg.model,
                         _meta(cfg, cfg.taxonomy, "camera-only"), cfg.device),
    }
    result: dict[str, Any] = {}
    for name in ARMS:
        result[name] = step(f"{name}: pseudo-labels", pseudo_label_arm, cfg, getattr(cfg, name), checkpoints[name],
                            target, out / name / "pseudo_labels", size)
        result[name]["iterations"] = int(read_checkpoint(checkpoints[name])["meta"]["iteration"])
        write_json(out / name / "scores.json", result[name])
    result.update({"class": cfg.rare_class, "taxonomy": cfg.taxonomy, "target_scenes": [d.name for d in target],
                   "timings_s": timings})
    write_json(out / "rare.json", result)
    echo(table(result, cfg.rare_class))
    return result
