"""CLI of the scenes stage: ``pc2d prepare`` and ``pc2d scene {info,export-las}``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    app.command("prepare", help=(
        "Register native LiDAR scans into prepared scene folders (crop, registration, intensity "
        "equalisation, labels, normals, optional camera colour). Resumable: complete scenes are skipped; a folder "
        "prepared with other settings is refused (or replaced with --force)."
    ))(prepare)
    scene_app = typer.Typer(help="Inspect and export prepared scene folders.", no_args_is_help=True)
    scene_app.command("info", help="Print a scene's meta.json summary and per-point counts.")(info)
    scene_app.command("export-las", help="Write a scene as LAS 1.2 (view it in CloudCompare).")(export_las)
    app.add_typer(scene_app, name="scene")


def prepare(
    dataset: str = typer.Option(..., help="Native format of --root: semantickitti, nuscenes, synlidar or folder (your own scans, docs/own-lidar.md)."),
    root: Path = typer.Option(..., help="Dataset root (SemanticKITTI/SynLiDAR: holds sequences/; nuScenes: dataroot)."),
    out: Path = typer.Option(..., help="Output folder; one sub-folder per scene."),
    split: str = typer.Option("all", help="Paper split to prepare: train, val, test or all."),
    sequences: Optional[list[str]] = typer.Option(
        None, "--sequences", help="Sequences (nuScenes: scene names), repeatable or comma-separated; beats --split."),
    preset: Optional[list[str]] = typer.Option(
        None, "--preset", help="Preset(s) of configs/scenes/ (tiny, demo, paper) or YAML paths, in order."),
    overrides: Optional[list[str]] = typer.Argument(
        None, help="key=value overrides of PrepareConfig, e.g. scans_per_scene=30 colourise=true."),
    quiet: bool = typer.Option(False, help="No progress bar."),
    force: bool = typer.Option(False, "--force", help="Replace scenes that --out holds from other settings "
                                                      "instead of refusing."),
) -> None:
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    base = {"dataset": dataset, "root": str(root), "out": str(out), "split": split}
    if sequences:
        base["sequences"] = [s for item in sequences for s in item.split(",") if s]
    cfg = load_config(PrepareConfig, [*(preset or []), base], overrides or [], group="scenes")
    paths = prepare_dataset(cfg, progress=not quiet, force=force)
    typer.echo(f"{len(paths)} scene(s) in {out}")


def info(scene_dir: Path = typer.Argument(..., help="A prepared scene folder.")) -> None:
    import numpy as np

    from pc2d.scenes.scene import Scene

    s = Scene.load(scene_dir)
    meta = {k: v for k, v in s.meta.items() if k not in ("scans", "extension", "key_frame", "timestamps_us", "config")}
    typer.echo(json.dumps(meta, indent=2))
    src = np.bincount(np.asarray(s.label_source), minlength=3)
    labels, counts = np.unique(np.asarray(s.labels), return_counts=True)
    typer.echo(f"points {s.num_points}, scans {len(s.scans)}, annotated {src[1]}, propagated {src[2]}, none {src[0]}")
    typer.echo("raw labels: " + ", ".join(f"{int(k)}:{int(c)}" for k, c in zip(labels, counts)))
    typer.echo("arrays: " + ", ".join(sorted(p.stem for p in Path(scene_dir).glob("*.npy"))))


def export_las(
    scene_dir: Path = typer.Argument(..., help="A prepared scene folder."),
    out: Path = typer.Argument(..., help="The LAS file to write."),
    labels: Optional[Path] = typer.Option(
        None, help="A (N,) .npy of per-point labels (e.g. pseudo-labels) to write instead of the raw ones."),
) -> None:
    import numpy as np

    from pc2d.errors import DataError
    from pc2d.scenes.las import export_las as write
    from pc2d.scenes.scene import Scene

    s = Scene.load(scene_dir)
    lab = None
    if labels is not None:
        if not labels.exists():
            raise DataError(labels, "not found")
        try:
            lab = np.load(labels)
        except (ValueError, EOFError) as e:
            raise DataError(labels, f"not a readable .npy array: {e}") from None
    write(s, out, lab)
    typer.echo(f"wrote {out} ({s.num_points} points)")
