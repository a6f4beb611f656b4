"""A non-editable install ships every preset: build a wheel of this checkout, install it into a fresh virtual
environment (its dependencies from the running interpreter's site-packages) and load every preset there."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

LOAD_ALL = """
import json, sys, pc2d
from pc2d.presets import every_preset, load_preset
loaded = [(g, n, len(load_preset(g, n))) for g, n in every_preset()]
json.dump({"file": pc2d.__file__, "loaded": loaded}, sys.stdout)
"""


def run(*args: str | Path, cwd: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_a_wheel_in_a_fresh_venv_loads_every_preset(tmp_path: Path) -> None:
    from pc2d.presets import every_preset

    source = tmp_path / "source"  # a copy: the wheel build writes build/ and *.egg-info beside the sources
    shutil.copytree(REPO / "src", source / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", tmp_path / "dist",
        source, cwd=tmp_path)
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", venv, cwd=tmp_path)
    python = venv / "bin" / "python"
    wheel = next((tmp_path / "dist").glob("pc2d-*.whl"))
    run(sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps", "--no-index", wheel,
        cwd=tmp_path)
    result = json.loads(run(python, "-c", LOAD_ALL, cwd=tmp_path))
    assert Path(result["file"]).is_relative_to(venv)  # the installed copy, not this checkout
    assert [(g, n) for g, n, _ in result["loaded"]] == list(every_preset())
    assert all(count >= 1 for _, _, count in result["loaded"])


def test_every_stage_preset_an_experiment_names_exists() -> None:
    from pc2d.presets import load_preset, names

    for experiment in names("experiments"):
        (cfg,) = load_preset("experiments", experiment)
        stages = {"scenes": cfg.prepare, "models2d": cfg.models2d, "fusion": cfg.fusion, "models3d": cfg.models3d}
        for group, spec in stages.items():
            for preset in spec.presets:
                assert preset.endswith(".yaml") or preset in names(group), (experiment, group, preset)
        for data in (cfg.source, cfg.target):
            assert all(p in names("sim") for p in data.simulate.presets), (experiment, data.simulate.presets)
