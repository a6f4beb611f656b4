"""CLI of the sim stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("simulate", help="(not built yet)")
    def simulate() -> None:
        raise typer.Exit(1)

