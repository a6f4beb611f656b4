"""CLI of the pipeline: ``pc2d demo``, ``pc2d run``, ``pc2d adapt``, ``pc2d ablate``, ``pc2d view``, ``pc2d rare``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def _experiment(config: str, overrides: Optional[list[str]]):  # type: ignore[no-untyped-def]
    from pc2d.config import load_config
    from pc2d.pipeline.config import ExperimentConfig

    return load_config(ExperimentConfig, [config], overrides or [], group="experiments")


def _seed_list(seeds: str) -> list[int]:
    """``0,1,2`` -> [0, 1, 2]."""
    return [int(k) for k in seeds.split(",") if k.strip()]


def demo(
    out: Path = typer.Option(Path("demo_out"), help="Output folder (a re-run resumes and skips finished stages)."),
    seed: int = typer.Option(0, help="Seed of the synthetic world and of every stage."),
    seeds: Optional[str] = typer.Option(None, help="Comma-separated world seeds (e.g. 0,1,2): one run per seed in OUT/seed-K, then mean ± std per method and class in OUT/seeds_report.md."),
    device: str = typer.Option("cpu", help="cpu or cuda."),
    jobs: int = typer.Option(2, min=1, help="Stages run side by side where their inputs allow (each in its own process, log in OUT/<stage>/log.txt); the results do not depend on it. 1: one after another."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of the experiment, e.g. models2d.overrides=[iterations=200]."),
) -> None:
    """The whole method on the embedded synthetic world (nuScenes-format source -> SemanticKITTI-format
    target, the paper's NS -> SK10): simulate, prepare, PC2D ensemble of three modalities, pseudo-labels,
    3D pre-training and fine-tuning, baselines; prints the results table and writes summary.json and
    report.md in OUT."""
    from pc2d.pipeline.experiment import run_experiment

    if seeds:
        from pc2d.pipeline.seeds import run_seeds

        run_seeds(lambda k: _experiment("demo", [f"seed={k}", *(overrides or [])]), _seed_list(seeds), out,
                  device=device, jobs=jobs)
        typer.echo((out / "seeds_report.md").read_text())
        return
    cfg = _experiment("demo", [f"seed={seed}", *(overrides or [])])
    run_experiment(cfg, out, device=device, jobs=jobs)
    typer.echo(f"report: {out / 'report.md'}")


def run(
    config: str = typer.Argument(..., help="Experiment YAML (or a preset of configs/experiments/: demo, tiny, ns2sk10, sk10_to_ns, sl2sk19, *_synthetic)."),
    out: Path = typer.Option(..., help="Output folder; finished stages are skipped on a re-run."),
    force: Optional[list[str]] = typer.Option(None, "--force", help="Re-run this stage even if finished (repeatable)."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda (default: the config's)."),
    jobs: int = typer.Option(1, min=1, help="Stages run side by side where their inputs allow (each in its own process, log in OUT/<stage>/log.txt); the results do not depend on it. Mind the memory of one GPU before raising it."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of the experiment config."),
) -> None:
    """Run a resumable multi-stage experiment from one YAML file."""
    from pc2d.pipeline.experiment import run_experiment

    run_experiment(_experiment(config, overrides), out, force=force or [], device=device, jobs=jobs)


def ablate(
    config: str = typer.Argument("demo", help="Experiment YAML or preset whose data and presets the ablation uses."),
    out: Path = typer.Option(..., help="Output folder (shares the experiment's stages: simulate, prepare)."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of the experiment config."),
) -> None:
    """The paper's ablation table (a)-(e): pseudo-label mIoU of the target training scans as the method's
    ingredients are added: (a) camera-image 2D model on car views, (b) + PC2D training, (c) + occlusion
    (OCL), (d) + the four pose families (VCP), (e) + the multi-modal ensemble (MMods)."""
    from pc2d.pipeline.ablation import run_ablation

    run_ablation(_experiment(config, overrides), out, device=device)


def view(
    path: Path = typer.Argument(..., help="A prepared scene folder, or a scan .bin file."),
    out: Path = typer.Option(..., help="PNG to write (top view and perspective view side by side)."),
    labels: Optional[Path] = typer.Option(None, help="Label array: .npy of internal ids, or a .label file (raw ids); default: the ground truth."),
    taxonomy: str = typer.Option("common10", help="Class system used to colour the labels."),
    dataset: Optional[str] = typer.Option(None, help="Raw system of raw labels (default: the scene's dataset; semantickitti for .bin)."),
) -> None:
    """Write a PNG of a scene or scan coloured by a label array (top view + perspective view)."""
    from pc2d.report.view import view_png

    typer.echo(f"wrote {view_png(path, out, labels, taxonomy, dataset)}")


def rare(
    config: str = typer.Argument("rare_demo", help="Rare-class experiment YAML or preset (rare_demo, rare_tiny, paper)."),
    out: Path = typer.Option(..., help="Output folder; writes rare.json (finished stages are skipped on a re-run)."),
    seeds: Optional[str] = typer.Option(None, help="Comma-separated world seeds (e.g. 0,1,2): one run per seed in OUT/seed-K (every seed of the config shifted by K), then mean ± std per arm in OUT/rare_seeds.md."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of the rare-class config, e.g. finetune.iterations=500 finetune.optim.lr=3e-4."),
) -> None:
    """Rare classes (paper §4.6): traffic signs with 2D labels only, baseline (camera-only 2D model on
    car views) vs the method (PC2D pre-training, then camera fine-tuning with the first stage frozen)."""
    if seeds:
        from pc2d.rare.seeds import run_rare_seeds

        run_rare_seeds(config, _seed_list(seeds), out, overrides or [])
        return
    from pc2d.rare.experiment import run_rare

    run_rare(config, out, overrides or [])


def adapt(
    target: Path = typer.Option(..., help="Your scan folder (.bin/.pcd/.ply/.las/.laz; poses.txt optional)."),
    out: Path = typer.Option(..., help="Output folder; finished stages are skipped on a re-run."),
    preset: str = typer.Option("demo", help="Experiment preset giving the source and every stage's settings (demo, tiny, ns2sk10, ...)."),
    source_dataset: Optional[str] = typer.Option(None, help="Format of --source-root: semantickitti, nuscenes or synlidar (default: the preset's)."),
    source_root: Optional[Path] = typer.Option(None, help="A real labelled source dataset (default: the preset's source, simulated)."),
    intensity_range: Optional[float] = typer.Option(None, help="The target sensor's full intensity scale, e.g. 1, 255 or 65535 (default: guessed)."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda (default: the preset's)."),
    overrides: Optional[list[str]] = typer.Argument(None, help="key=value overrides of the experiment config."),
) -> None:
    """From a labelled source and your unlabelled scans to a fine-tuned model and every scan labelled in its
    own file type (LAS classification, PLY/PCD label column, .label beside .bin), plus a label-free report."""
    from pc2d.pipeline.adapt import adapt_config, run_adapt

    cfg = adapt_config(preset, target, source_dataset, source_root, intensity_range, overrides or [])
    ctx = run_adapt(cfg, out, device=device)
    typer.echo(f"labelled scans: {ctx.results['predict']['labelled']}")
    typer.echo(f"report: {ctx.results['adapt_report']['report']}")


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""

    app.command("demo")(demo)
    app.command("run")(run)
    app.command("ablate")(ablate)
    app.command("view")(view)
    app.command("rare")(rare)
    app.command("adapt")(adapt)
