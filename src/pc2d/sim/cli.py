"""CLI of the sim stage: ``pc2d simulate`` writes a synthetic dataset in a native format."""

from __future__ import annotations

from pathlib import Path

import typer

from pc2d.sim.config import SIM_FORMATS


def simulate(
    fmt: str = typer.Option("semantickitti", "--format", "-f",
                            help=f"Dataset format to write: {', '.join(SIM_FORMATS)}."),
    out: Path = typer.Option(..., "--out", "-o", help="Dataset root to write (created if missing)."),
    preset: str = typer.Option("demo", help="Size preset in configs/sim/: tiny (tests, seconds) or demo (CPU "
                               "demo, < 60 s), or a YAML path with one section per format."),
    seed: int = typer.Option(0, help="Random seed; the same seed and options give byte-identical files."),
    sequences: int = typer.Option(None, help="Number of sequences (nuScenes: scenes); default: the preset's."),
    scans: int = typer.Option(None, help="Scans per sequence (nuScenes: sweeps at 20 Hz); default: the preset's."),
    lidar: str = typer.Option(None, help="LiDAR model from configs/sim/lidar/ (hdl64, hdl32, synlidar) instead "
                              "of the format's own, e.g. to separate the sensor gap from the scene gap."),
    progress: bool = typer.Option(True, help="Show a progress bar per sequence."),
    force: bool = typer.Option(False, "--force", help="Replace a dataset that --out holds from another "
                               "config (seed, sizes, sensor...) instead of refusing."),
    overrides: list[str] = typer.Argument(None, help="Config overrides key=value, e.g. style.road_width=[8,12] "
                                          "lidar.range_noise=0.05 camera.enabled=false."),
) -> None:
    """Write a synthetic driving dataset (procedural streets, ray-cast LiDAR and camera) in a native format.

    SemanticKITTI: sequences/XX/{velodyne,labels,image_2,image_2_labels,poses.txt,calib.txt,times.txt};
    nuScenes: v1.0-mini tables with lidarseg on key frames, the camera.channels (CAM_FRONT; up to all six),
    pc2d_camera_masks; SynLiDAR: sequences/XX/{velodyne,labels,poses.txt,times.txt}. Sequences already written
    are skipped; a root simulated with another config is refused (or replaced with --force).
    """
    from pc2d.sim.config import check, load_sim_config
    from pc2d.sim.simulate import sequence_names, simulate as run

    extra = [f"seed={seed}"] + ([f"num_scans={scans}"] if scans is not None else [])
    cfg = load_sim_config(fmt, preset, [*extra, *(overrides or [])], lidar=lidar)
    if sequences is not None:
        cfg.sequences = sequence_names(cfg, sequences)
        check(cfg)
    run(cfg, out, progress=progress, force=force)
    typer.echo(f"wrote {cfg.format} dataset ({len(cfg.sequences)} x {cfg.num_scans} scans, "
               f"sequences {', '.join(cfg.sequences)}) to {out}")


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""

    app.command("simulate")(simulate)
