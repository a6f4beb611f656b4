"""The command line lists every stage of the pipeline."""

from typer.testing import CliRunner

from pc2d.cli import app


def test_help_lists_every_stage() -> None:
    result = CliRunner().invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("simulate", "prepare", "generate", "train-2d", "pseudo-label", "train-3d", "predict",
                    "evaluate", "taxonomy", "demo", "run", "ablate", "view", "rare"):
        assert command in result.output
