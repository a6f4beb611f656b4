"""The ``pc2d`` command: one sub-command per pipeline stage, registered by each stage package's ``cli.py``.

Stage modules import their heavy dependencies (torch, open3d, transformers) inside the command bodies, so that
``pc2d --help`` stays instant.
"""

from __future__ import annotations

import sys

import typer

from pc2d.errors import Pc2dError

app = typer.Typer(
    name="pc2d",
    help=(
        "Multi-view projection for unsupervised domain adaptation in LiDAR semantic segmentation.\n\n"
        "Pipeline: simulate -> prepare -> generate -> train-2d -> pseudo-label -> train-3d -> predict -> "
        "evaluate. `pc2d demo` runs all of it on the embedded synthetic world."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

STAGES = ("sim", "datasets", "scenes", "pc2d_datasets", "models2d", "fusion", "models3d", "pipeline")


def _register_all() -> None:
    import importlib

    for stage in STAGES:
        importlib.import_module(f"pc2d.{stage}.cli").register(app)


_register_all()


def main() -> None:
    """Console entry point: runs the app and turns pc2d's own errors into one clear line and exit code 2."""
    try:
        app()
    except Pc2dError as e:
        typer.secho(f"error: {e}", fg=typer.colors.RED, err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
