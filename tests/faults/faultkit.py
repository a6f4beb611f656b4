"""Helpers of the fault suite: run ``pc2d`` in-process through ``main``, check what the user sees, snapshot
folders, and the small inputs several cases share."""

from __future__ import annotations

import hashlib
import io
import shutil
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Run:
    """What the user sees: the exit status and everything printed."""

    code: int
    output: str


def run_pc2d(*args: object) -> Run:
    """``pc2d ARGS`` in this process, through ``main`` (exit status, stdout and stderr together)."""
    from pc2d.cli import main

    buf = io.StringIO()
    with redirect_stdout(buf), redirect_stderr(buf):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else int(e.code is not None)
    return Run(code, buf.getvalue())


def assert_refused(run: Run, *names: object, code: int = 2) -> None:
    """Exit ``code``, one clear message (no traceback) that names every one of ``names``."""
    assert run.code == code, run.output
    assert "Traceback" not in run.output, run.output
    for name in names:
        assert str(name) in run.output, f"{name!r} not named in: {run.output}"


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) -> sha256 of its bytes; {} when the folder is absent.

    The empty lock file ``.pc2d.lock`` is left out: a refused run may leave it in a folder that existed.
    """
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".pc2d.lock"}


def copy(src: Path, dst: Path) -> Path:
    """A private copy of a shared fixture that a test may corrupt."""
    shutil.copytree(src, dst)
    return dst


def prepare_args(root: Path, out: Path, *extra: object, dataset: str = "semantickitti") -> list[object]:
    """``pc2d prepare`` of the tiny preset, quiet."""
    return ["prepare", "--dataset", dataset, "--root", root, "--out", out, "--preset", "tiny", "--quiet", *extra]


def tiny_checkpoint(path: Path, seed: int) -> Path:
    """An untrained tiny MinkUNet checkpoint (the predict faults need a model, not a good one)."""
    import torch

    from pc2d.config import load_config, to_dict
    from pc2d.models3d.checkpoint import save_checkpoint
    from pc2d.models3d.config import Train3DConfig
    from pc2d.models3d.minkunet import build_minkunet
    from pc2d.taxonomy import get_system

    cfg = load_config(Train3DConfig, ["tiny"], [f"seed={seed}"], group="models3d")
    num_classes = get_system(cfg.data.taxonomy).num_classes
    torch.manual_seed(seed)
    model = build_minkunet(cfg.model, cfg.data.features, num_classes)
    return save_checkpoint(path, {"model": model.state_dict(), "config": to_dict(cfg), "num_classes": num_classes,
                                  "taxonomy": cfg.data.taxonomy, "iteration": 0, "total_iterations": 0})


def predict_args(root: Path, checkpoint: Path, out: Path, *extra: object) -> list[object]:
    """``pc2d predict`` of every sequence of a SemanticKITTI root on the CPU."""
    return ["predict", "--dataset", "semantickitti", "--root", root, "--checkpoint", checkpoint, "--out", out,
            "--split", "all", "--device", "cpu", *extra]
