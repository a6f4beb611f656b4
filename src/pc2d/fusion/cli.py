"""CLI of the fusion stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("pseudo-label", help="(not built yet)")
    def pseudo_label() -> None:
        raise typer.Exit(1)

