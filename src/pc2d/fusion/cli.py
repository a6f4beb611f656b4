"""CLI of the fusion stage: ``pc2d pseudo-label``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def pseudo_label(
    scenes: Path = typer.Option(..., "--scenes", help="folder of prepared scenes (`pc2d prepare` output) or one scene"),
    ensemble: Path = typer.Option(..., "--ensemble", help="ensemble YAML (taxonomy + members) from `pc2d train-2d`"),
    out: Path = typer.Option(..., "--out", help="output folder (scenes/, sequences/ or lidarseg/)"),
    preset: Optional[list[str]] = typer.Option(
        None, "--preset", help="fusion preset(s) of configs/fusion/ (tiny, demo, paper, authors) or YAML paths; none: the paper's "
                 "settings"),
    device: str = typer.Option("cpu", "--device", help="torch device: cpu, cuda (under torchrun: the rank's GPU)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bars"),
    force: bool = typer.Option(False, "--force", help="replace pseudo-labels that --out holds from other "
                                                      "settings, ensemble or scenes instead of refusing"),
    overrides: Optional[list[str]] = typer.Argument(None, help="config overrides key=value"),
) -> None:
    """``pc2d pseudo-label`` (its help is in ``register``)."""
    from pc2d.config import load_config
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.runtime import process_group, resolve_device

    cfg = load_config(FusionConfig, preset or [], overrides or [], group="fusion")
    scene_dirs = find_scenes(scenes)
    dev = resolve_device(device)
    with process_group(dev) as info:
        ens = load_ensemble(ensemble, dev)
        done = pseudo_label_scenes(scene_dirs, ens, cfg, out, device, progress=not quiet, force=force)
        typer.echo(f"rank {info.rank}/{info.world}: labelled {len(done)} scene(s), "
                   f"{len(scene_dirs)} in total, into {out}")


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""

    app.command(
        "pseudo-label",
        help=(
            "Pseudo-label prepared target scenes with a 2D ensemble: render the inference views of every scene, "
            "run each member on its modality, back-project the class scores onto the visible points (camera depth "
            "between near and far, occlusion test against a mesh or z-buffer depth map) and vote. Writes per-scene "
            "accumulators under OUT/scenes/ and per-scan pseudo-labels in the target's native format (readable by "
            "`pc2d evaluate --pred OUT`). Finished scenes are skipped; under torchrun the scenes are split across "
            "ranks. Extra arguments are config overrides, e.g. occlusion=zbuffer counts.car=100 smooth_k=8."
        ),
    )(pseudo_label)
