"""CLI of the models2d stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("train-2d", help="(not built yet)")
    def train_2d() -> None:
        raise typer.Exit(1)

