"""CLI of the models3d stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("train-3d", help="(not built yet)")
    def train_3d() -> None:
        raise typer.Exit(1)

    @app.command("predict", help="(not built yet)")
    def predict() -> None:
        raise typer.Exit(1)

