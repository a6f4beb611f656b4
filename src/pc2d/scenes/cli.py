"""CLI of the scenes stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("prepare", help="(not built yet)")
    def prepare() -> None:
        raise typer.Exit(1)

