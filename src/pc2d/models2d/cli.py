"""CLI of the models2d stage: ``pc2d train-2d``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    app.command("train-2d", help=(
        "Train one 2D segmentation model per modality on PC2D views (on the fly from prepared scenes, or an "
        "exported PC2D dataset) and write <out>/ensemble.yaml listing the checkpoints. Iteration based; "
        "finished modalities are skipped, --resume continues interrupted ones. Multi-GPU / multi-node: run it "
        "under torchrun."
    ))(train_2d)


def train_2d(
    out: Path = typer.Option(..., help="Output folder: <out>/<modality>/{checkpoint.pt,tb/} and <out>/ensemble.yaml."),
    ensemble: Optional[Path] = typer.Option(None, help="Ensemble YAML whose members (modality, model, weight) to train; its taxonomy is used."),
    modality: Optional[list[str]] = typer.Option(None, "--modality", help="Modality to train (intensity, depth, normals, rgb); repeatable or comma-separated."),
    scenes: Optional[Path] = typer.Option(None, help="Folder of prepared scenes (views rendered on the fly)."),
    exported: Optional[str] = typer.Option(None, help="Exported PC2D dataset root instead of --scenes; '{modality}' in it is replaced."),
    model: Optional[str] = typer.Option(None, help="Zoo model for --modality members (default: the preset's), e.g. segformer-b0, mask2former-swin-tiny."),
    preset: Optional[list[str]] = typer.Option(None, "--preset", help="Preset(s) of configs/models2d/ (tiny, demo, paper) or YAML paths; default demo."),
    resume: bool = typer.Option(False, help="Continue unfinished runs from <out>/<modality>/checkpoint.pt (model, optimizer, schedule, iteration)."),
    force: bool = typer.Option(False, "--force", help="Replace a member trained with other settings (without: such a folder is refused)."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of Train2DConfig, e.g. iterations=500 optim.lr=3e-4 model.pretrained=nvidia/mit-b0."),
) -> None:
    from pc2d.config import load_config
    from pc2d.errors import ConfigError
    from pc2d.models2d.config import Train2DConfig
    from pc2d.models2d.ensemble import MemberSpec, read_ensemble_file
    from pc2d.models2d.train import train_ensemble

    base: dict = {"data": {"exported": exported}} if exported else {}
    members: list[MemberSpec] = []
    if ensemble is not None:
        taxonomy, members = read_ensemble_file(ensemble)
        base["taxonomy"] = taxonomy
    cfg = load_config(Train2DConfig, [*(preset or ["demo"]), base], overrides or [], group="models2d")
    names = [m for item in modality or [] for m in item.split(",") if m]
    members += [MemberSpec(modality=m, model=model or cfg.model.name) for m in names]
    if not members:
        raise ConfigError("train-2d needs --ensemble FILE or at least one --modality")
    path = train_ensemble(cfg, members, scenes, out, resume=resume, force=force)
    typer.echo(f"wrote {path}")
