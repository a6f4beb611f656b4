"""The readers and `evaluate` on the synthetic world's tiny datasets: oracle predictions score 100 mIoU."""

from pathlib import Path

import numpy as np

from pc2d.datasets import nuscenes as ns
from pc2d.datasets import semantickitti as sk
from pc2d.datasets.evaluate import evaluate


def test_semantickitti_oracle(sk_tiny: Path, tmp_path: Path) -> None:
    seq = sk.Sequence(sk_tiny, "00")
    assert seq.lidar_poses.shape == (seq.num_scans, 4, 4)
    for i in range(seq.num_scans):
        sk.write_prediction(tmp_path, "00", seq.frames[i], seq.labels(i))
    report = evaluate("semantickitti", sk_tiny, tmp_path, "common10", progress=False).report()
    assert report["miou"] == 100.0 and report["acc"] == 100.0 and report["num_scans"] == seq.num_scans
    # one scan all wrong (every point predicted unlabelled) lowers the score under the semantickitti rule only
    sk.write_prediction(tmp_path, "00", seq.frames[0], np.zeros_like(seq.labels(0)))
    result = evaluate("semantickitti", sk_tiny, tmp_path, "common10", progress=False)
    assert result.report()["miou"] < 100.0 and result.report("nuscenes")["miou"] == 100.0


def test_nuscenes_oracle(ns_tiny: Path, tmp_path: Path) -> None:
    reader = ns.NuScenesReader(ns_tiny)
    (scene,) = reader.scene_names()
    sweeps = reader.sweeps(scene)
    keys = [s for s in sweeps if s.is_key_frame]
    assert len(keys) >= 2 and len(sweeps) > len(keys)
    for s in keys:
        ns.write_lidarseg(tmp_path, s.token, reader.labels(s))
        assert len(reader.points(s)) == len(reader.labels(s))
    report = evaluate("nuscenes", ns_tiny, tmp_path, "common10", progress=False).report()
    assert report["miou"] == 100.0 and report["num_scans"] == len(keys) and report["units"] == [scene]


def test_synlidar_oracle_through_the_cli(sl_tiny: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from pc2d.cli import app
    from pc2d.datasets import synlidar

    seq = synlidar.Sequence(sl_tiny, "00")
    for i in range(seq.num_scans):
        synlidar.write_prediction(tmp_path / "pred", "00", seq.frames[i], seq.labels(i))
    result = CliRunner().invoke(app, ["evaluate", "--dataset", "synlidar", "--root", str(sl_tiny), "--pred",
                                      str(tmp_path / "pred"), "--taxonomy", "sk19", "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    assert '"miou": 100.0' in (tmp_path / "s.json").read_text()
