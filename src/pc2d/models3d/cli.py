"""CLI of the 3D stage: ``pc2d train-3d`` (pre-training, fine-tuning, self-training) and ``pc2d predict``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def _groups(sequences: Optional[str]) -> list[str]:
    return [s.strip() for s in sequences.split(",") if s.strip()] if sequences else []


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    app.command("train-3d")(train_3d_cmd)
    app.command("predict")(predict_cmd)


def train_3d_cmd(
    dataset: str = typer.Option(..., help="Dataset format of --root: semantickitti, synlidar, nuscenes or folder (a scan folder, --split all)."),
    root: Path = typer.Option(..., help="Dataset root in its native layout (sequences/... or v1.0-*/...)."),
    out: Path = typer.Option(..., help="Run folder: last.pt (for --resume), model.pt (final), tb/, train_log.jsonl."),
    labels: str = typer.Option("gt", help="'gt' for the dataset's own labels (source pre-training), or the root "
                                          "of a pseudo-label tree written by `pc2d pseudo-label` (fine-tuning)."),
    init: Optional[Path] = typer.Option(None, help="Checkpoint to fine-tune from (the source model); without it "
                                                   "the network is trained from scratch."),
    preset: list[str] = typer.Option(["demo"], help="Config preset(s) of configs/models3d/ (tiny, demo, paper) or "
                                                    "YAML files, merged in order."),
    split: Optional[str] = typer.Option(None, help="Named split of the dataset (train, val, test, ...) or 'all'."),
    sequences: Optional[str] = typer.Option(None, help="Comma-separated sequences / nuScenes scene names "
                                                       "(overrides --split)."),
    taxonomy: Optional[str] = typer.Option(None, help="Target class system (common10, sk19, ns16, ...)."),
    device: Optional[str] = typer.Option(None, help="auto, cpu, cuda or cuda:N."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last.pt."),
    self_train: bool = typer.Option(False, "--self-train", help="Peer baseline: pseudo-label the target scans "
                                                                "with the --init model's confident predictions, "
                                                                "then fine-tune on them."),
    overrides: Optional[list[str]] = typer.Argument(None, help="Config overrides key=value, e.g. lr=0.004 "
                                                               "data.voxel_size=0.1 iterations=200."),
) -> None:
    """Train a MinkUNet: source pre-training on labelled scans, or fine-tuning of --init on pseudo-labels.

    Multi-process: torchrun --nproc_per_node N -m pc2d.cli train-3d ... (DDP, pc2d.runtime).
    """
    from pc2d.config import load_config
    from pc2d.models3d.config import Train3DConfig

    keys = [f"data.dataset={dataset}", f"data.root={root}", f"data.labels={labels}", f"out={out}"]
    keys += [f"init={init}"] if init else []
    keys += [f"data.split={split}"] if split else []
    keys += [f"data.taxonomy={taxonomy}"] if taxonomy else []
    keys += [f"device={device}"] if device else []
    cfg = load_config(Train3DConfig, preset, keys + list(overrides or []), group="models3d")
    if sequences:  # set after parsing: a dotlist would read "08" as the number 8
        cfg.data.sequences = _groups(sequences)
    from pc2d.rerun import output_lock

    with output_lock(cfg.out):
        if self_train:
            from pc2d.models3d.self_train import self_train as run_self_train

            path = run_self_train(cfg, resume=resume)
        else:
            from pc2d.models3d.train import train_3d

            path = train_3d(cfg, resume=resume)
    typer.echo(f"checkpoint: {path}")


def predict_cmd(
    dataset: str = typer.Option(..., help="Dataset format of --root: semantickitti, synlidar, nuscenes or folder (a scan folder, --split all)."),
    root: Path = typer.Option(..., help="Dataset root in its native layout."),
    checkpoint: Path = typer.Option(..., help="A 3D checkpoint (model.pt or last.pt of `pc2d train-3d`)."),
    out: Path = typer.Option(..., help="Prediction root: sequences/XX/predictions/NNNNNN.label (raw ids) or "
                                       "lidarseg/<split>/<token>_lidarseg.bin, as `pc2d evaluate` reads them."),
    split: str = typer.Option("test", help="Named split to predict, or 'all'."),
    sequences: Optional[str] = typer.Option(None, help="Comma-separated sequences / scene names (overrides --split)."),
    nuscenes_version: str = typer.Option("", help="nuScenes table folder (default: the single v1.0-* of --root)."),
    all_sweeps: bool = typer.Option(False, help="nuScenes: predict every sweep, not only the key frames."),
    device: str = typer.Option("auto", help="auto, cpu, cuda or cuda:N."),
    overwrite: bool = typer.Option(False, help="Re-predict scans whose prediction file already exists."),
    force: bool = typer.Option(False, "--force", help="Replace the predictions --out holds from another "
                                                      "checkpoint or dataset instead of refusing."),
    threads: Optional[int] = typer.Option(None, help="torch CPU threads (default: the checkpoint's `threads`; "
                                                     "0 = torch's setting)."),
) -> None:
    """Predict every scan of a dataset with a 3D checkpoint and write the native prediction files."""
    from pc2d.models3d.config import DataConfig, validate, Train3DConfig
    from pc2d.models3d.predict import predict_dataset

    data = DataConfig(dataset=dataset, root=str(root), split=split, sequences=_groups(sequences),
                      nuscenes_version=nuscenes_version, all_sweeps=all_sweeps)
    validate(Train3DConfig(data=data))
    n = predict_dataset(checkpoint, data, out, device=device, overwrite=overwrite, threads=threads, force=force)
    typer.echo(f"predicted {n} scans into {out}")
