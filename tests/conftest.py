"""Session-wide fixtures: tiny synthetic datasets in each native format, generated once per test session.

``sk_tiny`` (SemanticKITTI: sequence "00", 12 scans, image_2 + image_2_labels), ``ns_tiny`` (nuScenes
v1.0-mini: scene-0757, 21 sweeps of which 3 key frames with lidarseg, CAM_FRONT on key frames) and
``sl_tiny`` (SynLiDAR: sequence "00", 12 scans) are dataset roots of ``pc2d simulate --preset tiny --seed 0``;
``ns_six`` is ``ns_tiny`` with all six nuScenes cameras on key frames.
Treat them as read-only: other tests share them.
"""

from __future__ import annotations

import os
from pathlib import Path

# OpenMP threads that spin while waiting make 2-thread torch 10-40x slower whenever another process shares the
# cores (tests spawn DDP workers); passive waiting costs nothing when the cores are free. Set before torch loads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pytest


def _simulate(fmt: str, factory: pytest.TempPathFactory, *overrides: str, name: str = "tiny") -> Path:
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    return simulate(load_sim_config(fmt, "tiny", overrides), factory.mktemp(f"{fmt}_{name}"), progress=False)


@pytest.fixture(scope="session")
def sk_tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny SemanticKITTI-format dataset root."""
    return _simulate("semantickitti", tmp_path_factory)


@pytest.fixture(scope="session")
def ns_tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny nuScenes-format (v1.0-mini with lidarseg) dataset root."""
    return _simulate("nuscenes", tmp_path_factory)


@pytest.fixture(scope="session")
def ns_six(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``ns_tiny`` with the six cameras of nuScenes on its key frames."""
    from pc2d.datasets.nuscenes import CAMERAS

    return _simulate("nuscenes", tmp_path_factory, f"camera.channels=[{','.join(CAMERAS)}]", name="six")


@pytest.fixture(scope="session")
def sl_tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny SynLiDAR-format dataset root."""
    return _simulate("synlidar", tmp_path_factory)
