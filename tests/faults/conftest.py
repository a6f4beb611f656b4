"""The fault suite: pc2d as a hostile user meets it, one case per test.

Every case runs ``pc2d.cli.main`` in-process (the real error path, not typer's test runner) on a copy of the
tiny simulated datasets of ``tests/conftest.py`` that the test corrupts, and checks the exit status, that no
traceback is shown, that the message names the file or key, and that the output folder did not change.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from faultkit import copy, prepare_args, run_pc2d, tiny_checkpoint


@pytest.fixture
def sk_root(sk_tiny: Path, tmp_path: Path) -> Path:
    """A private copy of the tiny SemanticKITTI root (sequence 00, 12 scans)."""
    return copy(sk_tiny, tmp_path / "sk")


@pytest.fixture
def sl_root(sl_tiny: Path, tmp_path: Path) -> Path:
    """A private copy of the tiny SynLiDAR root."""
    return copy(sl_tiny, tmp_path / "sl")


@pytest.fixture
def ns_root(ns_tiny: Path, tmp_path: Path) -> Path:
    """A private copy of the tiny nuScenes root."""
    return copy(ns_tiny, tmp_path / "ns")


@pytest.fixture(scope="session")
def sk_scenes(sk_tiny: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny SemanticKITTI root prepared with the tiny preset (shared: copy before changing)."""
    out = tmp_path_factory.mktemp("faults_scenes") / "scenes"
    run = run_pc2d(*prepare_args(sk_tiny, out))
    assert run.code == 0, run.output
    return out


@pytest.fixture(scope="session")
def checkpoints(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two different tiny 3D checkpoints."""
    d = tmp_path_factory.mktemp("faults_ckpt")
    return tiny_checkpoint(d / "a.pt", 0), tiny_checkpoint(d / "b.pt", 1)


