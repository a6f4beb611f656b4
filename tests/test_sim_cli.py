"""``pc2d simulate``: byte-identical output for the same seed, resumable, clear errors."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.errors import ConfigError


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.md5(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _simulate(*args: str):
    result = CliRunner().invoke(app, ["simulate", "--no-progress", *args])
    assert result.exit_code == 0, result.output
    return result


@pytest.mark.parametrize("fmt", ["semantickitti", "nuscenes"])
def test_same_seed_and_options_give_byte_identical_files(tmp_path, fmt) -> None:
    scans = "11" if fmt == "nuscenes" else "3"
    opts = ["--format", fmt, "--scans", scans, "--sequences", "1", "lidar.azimuth_steps=128", "camera.scale=0.1"]
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        _simulate("--out", str(tmp_path / name), "--seed", seed, *opts)
    a, b, c = (_hashes(tmp_path / n) for n in "abc")
    assert a == b and len(a) > 10
    data = [k for k in a if k.endswith((".bin", ".label"))]
    assert data and all(a[k] != c.get(k) for k in data)  # another seed, another world


def test_cli_writes_the_requested_sequences_and_skips_them_on_rerun(tmp_path) -> None:
    out = tmp_path / "sl"
    result = _simulate("--format", "synlidar", "--out", str(out), "--sequences", "2", "--scans", "2",
                       "lidar.azimuth_steps=64")
    assert "sequences 00, 01" in result.output
    seqs = sorted(p.name for p in (out / "sequences").iterdir())
    assert seqs == ["00", "01"] and len(list((out / "sequences" / "01" / "velodyne").iterdir())) == 2
    stamp = (out / "sequences" / "00" / "poses.txt").stat().st_mtime_ns
    _simulate("--format", "synlidar", "--out", str(out), "--sequences", "2", "--scans", "2", "lidar.azimuth_steps=64")
    assert (out / "sequences" / "00" / "poses.txt").stat().st_mtime_ns == stamp


def test_cli_rejects_an_unknown_format_and_bad_override(tmp_path) -> None:
    result = CliRunner().invoke(app, ["simulate", "--format", "kitti360", "--out", str(tmp_path)])
    assert isinstance(result.exception, ConfigError) and "kitti360" in str(result.exception)
    result = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path), "lidar.no_such_key=1"])
    assert isinstance(result.exception, ConfigError)
    result = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path), "--lidar", "hdl128"])
    assert isinstance(result.exception, ConfigError) and "hdl128" in str(result.exception)
    result = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path), "--sequences", "0"])
    assert isinstance(result.exception, ConfigError) and "sequences" in str(result.exception)
    result = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path), "lidar.min_range=200"])
    assert isinstance(result.exception, ConfigError) and "min_range" in str(result.exception)
    for fmt, channels in (("nuscenes", "[CAM_FRONT,CAM_TOP]"), ("nuscenes", "[]"), ("semantickitti", "[CAM_BACK]")):
        result = CliRunner().invoke(app, ["simulate", "--format", fmt, "--out", str(tmp_path),
                                          f"camera.channels={channels}"])
        assert isinstance(result.exception, ConfigError) and "camera.channels" in str(result.exception)


def test_size_presets_compose_in_order() -> None:
    from pc2d.sim.config import load_sim_config

    demo, tiny = load_sim_config("semantickitti", "demo"), load_sim_config("semantickitti", "tiny")
    assert demo.num_scans != tiny.num_scans
    assert load_sim_config("semantickitti", ["demo", "tiny"]).num_scans == tiny.num_scans  # the last one wins
    assert load_sim_config("semantickitti", ["tiny", "demo"]).num_scans == demo.num_scans
