"""Where an experiment's stages read and write, and the stage configs they derive from the experiment: shared by
the stages (``pipeline.experiment``, ``pipeline.ablation``) and the report (``report.experiment``), which reads
what the stages wrote."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from pc2d.config import load_config
from pc2d.pipeline.config import DataSpec
from pc2d.pipeline.runner import Context


def data_root(ctx: Context, role: str) -> Path:
    """The dataset root of ``role`` (source/target): the configured one, or the simulated one."""
    spec: DataSpec = getattr(ctx.cfg, role)
    return Path(spec.root) if spec.root else ctx.out / "simulate" / role


def units(spec: DataSpec, which: str) -> tuple[list[str], str]:
    """(explicit sequences/scenes, split name) of the train, val or test part of a dataset."""
    return list(getattr(spec, which)), getattr(spec, f"{which}_split")


def scenes_dir(ctx: Context, role: str) -> Path:
    """The prepared scenes of ``role`` (source/target)."""
    return ctx.out / "prepare" / role


def train2d_config(ctx: Context) -> Any:
    """The experiment's 2D training config (its presets and overrides, its taxonomy, seed and device)."""
    from pc2d.models2d.config import Train2DConfig

    spec = ctx.cfg.models2d
    own = {"taxonomy": ctx.cfg.taxonomy, "seed": ctx.cfg.seed, "device": ctx.device}
    return load_config(Train2DConfig, [*spec.presets, own], spec.overrides, group="models2d")


def fusion_config(ctx: Context, extra: list[str] = ()) -> Any:
    """The experiment's fusion config (its presets and overrides, ``extra`` overrides, its seed)."""
    from pc2d.fusion.config import FusionConfig

    return load_config(FusionConfig, [*ctx.cfg.fusion.presets, {"seed": ctx.cfg.seed}],
                       [*ctx.cfg.fusion.overrides, *extra], group="fusion")


def train3d_config(ctx: Context, role: str, out: Path, labels: str = "gt", init: str = "",
                   mix_source: bool = False) -> Any:
    """The 3D training config of a run on ``role``'s training part into ``out`` (``labels``: gt or a tree of
    pseudo-labels; ``init``: the checkpoint to fine-tune; ``mix_source``: the preset's ``mix.share`` of every
    fine-tuning batch comes from the labelled source scans, else mixing is off)."""
    from pc2d.models3d.config import MixConfig, Train3DConfig

    spec: DataSpec = getattr(ctx.cfg, role)
    seqs, split = units(spec, "train")
    data = {"dataset": spec.dataset, "root": str(data_root(ctx, role)), "labels": labels,
            "taxonomy": ctx.cfg.taxonomy, "split": split, "sequences": seqs}
    src_seqs, src_split = units(ctx.cfg.source, "train")
    mix = {"dataset": ctx.cfg.source.dataset, "root": str(data_root(ctx, "source")), "split": src_split,
           "sequences": src_seqs}
    cfg = load_config(Train3DConfig, [*ctx.cfg.models3d.presets, {
        "data": data, "out": str(out), "init": init, "seed": ctx.cfg.seed, "device": ctx.device, "mix": mix}],
        ctx.cfg.models3d.overrides, group="models3d")
    return cfg if mix_source else replace(cfg, mix=MixConfig())
