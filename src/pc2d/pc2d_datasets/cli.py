"""CLI of the pc2d_datasets stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("generate", help="(not built yet)")
    def generate() -> None:
        raise typer.Exit(1)

