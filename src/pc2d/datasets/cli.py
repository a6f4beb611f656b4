"""CLI of the datasets stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("taxonomy", help="(not built yet)")
    def taxonomy() -> None:
        raise typer.Exit(1)

    @app.command("evaluate", help="(not built yet)")
    def evaluate() -> None:
        raise typer.Exit(1)

