"""CLI of the datasets stage: ``pc2d taxonomy show|list``, ``pc2d evaluate`` and ``pc2d poses``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer


def _show(source: str, target: str, as_json: bool) -> None:
    from pc2d.taxonomy import get_mapping, get_raw_system, get_system

    raw, system = get_raw_system(source), get_system(target)
    lut = get_mapping(source, target).lut
    if as_json:
        typer.echo(json.dumps({"source": source, "target": system.name, "classes": system.classes,
                               "map": {str(i): int(lut[i]) for i in raw.ids}}, indent=2))
        return
    typer.echo(f"{source} -> {system.name} ({system.num_classes} classes, 0 = ignore/background)")
    width = max(len(n) for n in raw.names.values())
    for i in raw.ids:
        k = int(lut[i])
        typer.echo(f"{int(i):>4}  {raw.names[int(i)]:<{width}}  -> {k:>2}  {system.classes[k]}")


def _list() -> None:
    from pc2d.taxonomy import ALIASES, get_raw_system, get_system, raw_system_names, target_system_names

    typer.echo("target systems (0 = ignore/background):")
    for name in target_system_names():
        alias = [a for a, t in ALIASES.items() if t == name]
        extra = f" (alias {', '.join(alias)})" if alias else ""
        typer.echo(f"  {name}{extra}: {', '.join(get_system(name).classes[1:])}")
    typer.echo("raw systems and the targets they map to:")
    for name in raw_system_names():
        raw = get_raw_system(name)
        typer.echo(f"  {name} ({len(raw.ids)} ids) -> {', '.join(raw.targets)}")


def _evaluate(dataset: str, root: Path, pred: Path, taxonomy: str, sequences: Optional[list[str]],
              scenes: Optional[list[str]], split: Optional[str], rule: str, version: Optional[str],
              unknown: str, json_out: Optional[Path]) -> None:
    from pc2d.datasets.evaluate import evaluate
    from pc2d.datasets.splits import get_split
    from pc2d.errors import ConfigError
    from pc2d.io import write_json
    from pc2d.metrics import RULES, format_table

    if rule not in RULES:
        raise ConfigError(f"unknown rule {rule!r}; known: {', '.join(RULES)}")
    if unknown not in ("error", "ignore"):
        raise ConfigError(f"--unknown-ids must be error or ignore, not {unknown!r}")
    units = _units([*(sequences or []), *(scenes or [])])  # the groups: sequences or nuScenes scenes
    if split is not None:
        if units is not None:
            raise ConfigError("give --split or --sequences/--scenes, not both")
        units = get_split(dataset, split)
    result = evaluate(dataset, root, pred, taxonomy, units, version, unknown)
    report = result.report(rule)
    typer.echo(format_table(result.confusion.scores(rule), result.class_names))
    typer.echo(f"{dataset}: {result.num_scans} scans of {', '.join(result.units)}")
    if json_out is not None:
        write_json(json_out, report)
        typer.echo(f"wrote {json_out}")


def _units(values: Optional[list[str]]) -> Optional[list[str]]:
    """Accept both repeated options and comma-separated lists (``--sequences 08,10``)."""
    if not values:
        return None
    return [v for item in values for v in item.split(",") if v]


def _poses(dataset: str, root: Path, max_range: float, voxel_size: Optional[float], ground: str,
           force: bool) -> None:
    from pc2d.datasets.folder import Sequence
    from pc2d.datasets.odometry import write_estimated_poses
    from pc2d.errors import ConfigError

    if dataset != "folder":
        raise ConfigError(f"pc2d poses estimates the poses of a scan folder (--dataset folder), not {dataset!r}")
    seq = Sequence(root)
    if seq.poses_path.exists() and not force:
        typer.echo(f"{seq.poses_path} exists (pass --force to estimate it again)")
        return
    path = write_estimated_poses(seq, max_range, voxel_size, ground)
    typer.echo(f"wrote {path} ({seq.num_scans} LiDAR poses, KITTI 3x4 rows, scan 0 = identity)")


def show(
    source: str = typer.Argument(..., help="raw system: semantickitti, nuscenes or synlidar"),
    target: str = typer.Argument(..., help="target system: common10 (alias dglss), uda, sk19, ns16, rare"),
    as_json: bool = typer.Option(False, "--json",
                                 help='print {"source", "target", "classes", "map": {"<raw id>": id}}'),
) -> None:
    _show(source, target, as_json)


def list_systems() -> None:
    _list()


def evaluate_cmd(
    dataset: str = typer.Option(..., help="semantickitti, nuscenes or synlidar"),
    root: Path = typer.Option(..., help="dataset root (holds sequences/ or the nuScenes tables)"),
    pred: Path = typer.Option(..., help="prediction tree, parallel to the dataset"),
    taxonomy: str = typer.Option("common10", help="target class system the scores are computed in"),
    sequences: Optional[list[str]] = typer.Option(
        None, help="sequences to score (repeat or comma-separate; default: those in the prediction tree)"),
    scenes: Optional[list[str]] = typer.Option(
        None, help="nuScenes scenes to score (default: those with predictions)"),
    split: Optional[str] = typer.Option(None, help="a named split preset instead (train, val, test, ...)"),
    rule: str = typer.Option("semantickitti", help=(
        "ignore rule: semantickitti (an ignore prediction on a labelled point is a miss; the paper's) or "
        "nuscenes (not counted, as the devkit does)")),
    version: Optional[str] = typer.Option(None, help="nuScenes table version (default: the one v1.0-* folder)"),
    unknown: str = typer.Option("error", "--unknown-ids", help=(
        "raw ids the dataset's table does not know: error (list them) or ignore (map them to class 0)")),
    json_out: Optional[Path] = typer.Option(None, "--json", help="write the scores and confusion matrix here"),
) -> None:
    _evaluate(dataset, root, pred, taxonomy, sequences, scenes, split, rule, version, unknown, json_out)


def poses_cmd(
    dataset: str = typer.Option("folder", help="folder (a folder of .bin/.pcd/.ply/.las/.laz scans)"),
    root: Path = typer.Option(..., help="the scan folder"),
    max_range: float = typer.Option(100.0, help="KISS-ICP: points farther than this (m) are not used"),
    voxel_size: Optional[float] = typer.Option(None, help="KISS-ICP map voxel (m); default max_range / 100"),
    ground: str = typer.Option("drop", help=(
        "drop: register the points above each scan's ground plane (the default; the synthetic world's flat "
        "ground pins ICP to zero motion); keep: every point, as KISS-ICP's own pipeline")),
    force: bool = typer.Option(False, help="estimate again even if poses.txt exists"),
) -> None:
    _poses(dataset, root, max_range, voxel_size, ground, force)


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    taxonomy = typer.Typer(help="Class systems and the mapping tables between them.", no_args_is_help=True)
    app.add_typer(taxonomy, name="taxonomy")

    taxonomy.command("show", help="Print the mapping of a raw dataset system onto a target system.")(show)
    taxonomy.command("list", help="List the target and raw class systems.")(list_systems)
    app.command("evaluate", help=(
        "Score native predictions against native ground truth: one confusion matrix over the whole split, "
        "per-class IoU, mIoU and accuracy. SemanticKITTI/SynLiDAR predictions: "
        "<pred>/sequences/XX/predictions/NNNNNN.label (uint32 raw ids); nuScenes: "
        "<pred>/lidarseg/<split>/<sample_data_token>_lidarseg.bin (uint8 raw ids, key frames)."))(evaluate_cmd)
    app.command("poses", help=(
        "Estimate the LiDAR poses of a scan folder with KISS-ICP and write them beside the scans as poses.txt "
        "(KITTI 3x4 rows, scan -> frame of the first scan). `pc2d prepare` runs this when poses.txt is missing.")
    )(poses_cmd)
