"""CLI of the pipeline stage (placeholder until the stage is built)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this stage's commands to the main app."""
    @app.command("demo", help="(not built yet)")
    def demo() -> None:
        raise typer.Exit(1)

    @app.command("run", help="(not built yet)")
    def run() -> None:
        raise typer.Exit(1)

    @app.command("ablate", help="(not built yet)")
    def ablate() -> None:
        raise typer.Exit(1)

    @app.command("view", help="(not built yet)")
    def view() -> None:
        raise typer.Exit(1)

    @app.command("rare", help="(not built yet)")
    def rare() -> None:
        raise typer.Exit(1)

