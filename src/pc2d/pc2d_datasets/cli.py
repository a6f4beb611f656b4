"""CLI of the PC2D stage: ``pc2d generate`` (export a PC2D dataset) and ``pc2d preview`` (a mosaic PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

SCENES_HELP = ("Prepared scenes: a folder of scene folders (used for train and val views), or one holding "
               "train/ and val/ folders of scenes.")
PRESET_HELP = "Preset(s) of configs/pc2d/ (tiny, demo, paper) or YAML paths, applied in order."
OVERRIDES_HELP = "key=value overrides of PC2DConfig, e.g. views.width=512 render.label_point_size=6."


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    app.command("generate", help=(
        "Render a PC2D dataset of one modality from prepared scenes and export it: <out>/<split>/images/*.png, "
        "labels/*.png (8-bit class ids of the taxonomy) and manifest.jsonl (scene, family, camera). "
        "Resumable: finished views are skipped."
    ))(generate)
    app.command("preview", help=(
        "Write a mosaic PNG of a few views per camera family (rows) in each modality plus the label image in "
        "the taxonomy's palette (columns), from the first scene."
    ))(preview)


def generate(
    scenes: Path = typer.Option(..., help=SCENES_HELP),
    out: Path = typer.Option(..., help="Output folder of the PC2D dataset (one per modality)."),
    modality: str = typer.Option("intensity", help="intensity, depth, normals or rgb."),
    taxonomy: str = typer.Option("common10", help="Target class system of the label images (common10, sk19, ...)."),
    preset: Optional[list[str]] = typer.Option(None, "--preset", help=PRESET_HELP),
    split: str = typer.Option("all", help="train, val or all."),
    seed: int = typer.Option(0, help="Seed of the camera placement (same seed, same dataset)."),
    with_preview: bool = typer.Option(False, "--preview", help="Also write <out>/preview.png."),
    overrides: Optional[list[str]] = typer.Argument(None, help=OVERRIDES_HELP),
    quiet: bool = typer.Option(False, help="No progress bar."),
) -> None:
    from pc2d.pc2d_datasets.export import generate as export

    cfg = _config(preset, overrides)
    splits = split_scenes(scenes)
    wanted = list(splits) if split == "all" else [split]
    for s in wanted:
        if s not in splits:
            raise typer.BadParameter(f"unknown split {s!r}; choose train, val or all", param_hint="--split")
        manifest = export(splits[s], out, modality, taxonomy, cfg, s, seed, progress=not quiet)
        typer.echo(f"{s}: {manifest}")
    if with_preview:
        _write_preview(splits["train"], out / "preview.png", [modality], taxonomy, cfg, 2, seed)


def preview(
    scenes: Path = typer.Option(..., help=SCENES_HELP),
    out: Path = typer.Option(..., help="The PNG to write."),
    modality: Optional[list[str]] = typer.Option(None, "--modality", help="Modality column(s); repeatable "
                                                 "(default intensity, depth, normals)."),
    taxonomy: str = typer.Option("common10", help="Class system whose palette colours the labels."),
    preset: Optional[list[str]] = typer.Option(None, "--preset", help=PRESET_HELP),
    per_family: int = typer.Option(2, help="Views per camera family (rows per family)."),
    seed: int = typer.Option(0, help="Seed of the camera placement."),
    overrides: Optional[list[str]] = typer.Argument(None, help=OVERRIDES_HELP),
) -> None:
    cfg = _config(preset, overrides)
    modalities = modality or ["intensity", "depth", "normals"]
    _write_preview(split_scenes(scenes)["train"], out, modalities, taxonomy, cfg, per_family, seed)


def _write_preview(scene_dirs: list[Path], out: Path, modalities: list[str], taxonomy: str, cfg: object,
                   per_family: int, seed: int) -> None:
    from pc2d.pc2d_datasets.preview import preview_mosaic, write_preview

    mosaic = preview_mosaic(scene_dirs, modalities, taxonomy, cfg, per_family, seed)  # type: ignore[arg-type]
    typer.echo(f"preview: {write_preview(out, mosaic)}")


def _config(preset: Optional[list[str]], overrides: Optional[list[str]]) -> object:
    from pc2d.config import load_config
    from pc2d.pc2d_datasets.config import PC2DConfig

    return load_config(PC2DConfig, preset or [], overrides or [], group="pc2d")


def split_scenes(root: Path) -> dict[str, list[Path]]:
    """Scene folders per split: ``root/train`` and ``root/val`` if present, else every scene for both."""
    from pc2d.errors import DataError
    from pc2d.scenes.scene import scene_folders

    def scenes_in(d: Path) -> list[Path]:
        if (d / "meta.json").is_file():
            return [d]
        return scene_folders(d)

    found = {s: scenes_in(root / s) for s in ("train", "val") if (root / s).is_dir()}
    found = {s: v for s, v in found.items() if v} or {s: scenes_in(root) for s in ("train", "val")}
    if not found.get("train"):
        raise DataError(root, "no prepared scenes here (folders with a meta.json); run `pc2d prepare` first")
    return found
