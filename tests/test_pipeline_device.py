"""``pc2d demo --device cpu`` reaches every stage that runs a model: its config or its device argument."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner


class Reached(Exception):
    """Raised by a stand-in of a stage's work: the device it was given."""

    def __init__(self, device: str):
        super().__init__(device)
        self.device = str(device)


def _stop_with(get_device):  # type: ignore[no-untyped-def]
    def stand_in(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise Reached(get_device(*args, **kwargs))

    return stand_in


@pytest.fixture
def demo_context(monkeypatch, tmp_path: Path):  # type: ignore[no-untyped-def]
    """The Context `pc2d demo --device cpu` gives its stages (nothing runs)."""
    from pc2d import cli
    from pc2d.pipeline import experiment

    seen = {}
    monkeypatch.setattr(experiment, "run_stages", lambda stages, ctx, force=(): seen.update(ctx=ctx))
    result = CliRunner().invoke(cli.app, ["demo", "--device", "cpu", "--jobs", "1", "--out", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    ctx = seen["ctx"]
    ctx.results = {"train_2d": {"ensemble": "ensemble.yaml"}, "pseudo_label": {"root": str(tmp_path / "pseudo")},
                   **{m: {"checkpoint": "model.pt"} for m in experiment.MODEL_METHODS}}
    return ctx


def test_device_reaches_every_stage(demo_context, monkeypatch) -> None:
    import pc2d.fusion.run
    import pc2d.models2d.ensemble
    import pc2d.models2d.train
    import pc2d.models3d.predict
    import pc2d.models3d.self_train
    import pc2d.models3d.train
    from pc2d.pipeline import experiment

    monkeypatch.setattr(pc2d.models2d.train, "train_ensemble", _stop_with(lambda cfg, *a, **k: cfg.device))
    monkeypatch.setattr(pc2d.models2d.ensemble, "load_ensemble", lambda path, device: device)
    monkeypatch.setattr(pc2d.fusion.run, "find_scenes", lambda root: [])
    monkeypatch.setattr(pc2d.fusion.run, "pseudo_label_scenes",
                        _stop_with(lambda scenes, ens, cfg, out, device, force: f"{ens}|{device}"))
    monkeypatch.setattr(pc2d.models3d.train, "train_3d", _stop_with(lambda cfg, *a, **k: cfg.device))
    monkeypatch.setattr(pc2d.models3d.self_train, "self_train", _stop_with(lambda cfg, *a, **k: cfg.device))
    monkeypatch.setattr(pc2d.models3d.predict, "predict_dataset", _stop_with(lambda *a, device, force: device))
    stages = {s.name: s.fn for s in experiment.STAGES}
    expected = {"train_2d": "cpu", "pseudo_label": "cpu|cpu", "source_only": "cpu", "finetuned": "cpu",
                "self_training": "cpu", "oracle": "cpu", "oracle_scratch": "cpu",
                **{experiment.score_name(m): "cpu" for m in experiment.MODEL_METHODS}}
    for name, device in expected.items():
        with pytest.raises(Reached) as got:
            stages[name](demo_context)
        assert got.value.device == device, name
    # the stages that run no model (simulate, prepare, evaluate: it scores label trees) and the report (its
    # figure reuses the fine-tuned model on ctx.device) are the rest
    assert set(stages) - set(expected) == {"simulate", "prepare", "evaluate", "report"}
    assert demo_context.device == "cpu"
