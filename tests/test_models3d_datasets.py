"""The 3D stage on the simulated datasets and SynLiDAR ids: reads scans with the taxonomy applied, writes native
predictions that `pc2d evaluate` scores, and reads nuScenes lidarseg predictions back as pseudo-labels."""

from dataclasses import replace

import numpy as np

from pc2d.datasets import synlidar
from pc2d.models3d.checkpoint import read_checkpoint
from pc2d.models3d.data import ScanSource
from pc2d.models3d.predict import predict_dataset
from pc2d.models3d.train import train_3d
from test_models3d_train import tiny_cfg, toy_scan

# SemanticKITTI raw id of the toy scans -> SynLiDAR id
TO_SYNLIDAR = {10: 1, 40: 8, 48: 9, 72: 22, 70: 20}


def _lut(table: dict[int, int]) -> np.ndarray:
    lut = np.zeros(256, dtype=np.int64)
    lut[list(table)] = list(table.values())
    return lut


def test_nuscenes_key_frames_train_predict_read_back_and_evaluate(ns_tiny, tmp_path) -> None:
    from pc2d.datasets.evaluate import evaluate

    cfg = tiny_cfg(ns_tiny, tmp_path / "run", "data.dataset=nuscenes", "iterations=2", "batch_size=1")
    source = ScanSource(cfg.data, require_labels=True)
    assert len(source) == 3  # the key frames of the 21 sweeps
    pts = source.points(0)
    assert pts.shape[1] == 4 and pts[:, 3].max() > 1.0  # raw 0..255 intensity
    assert source.labels(0, len(pts)).max() <= 10  # common10 ids
    ckpt = train_3d(cfg, progress=False)
    pred = tmp_path / "pred"
    assert predict_dataset(ckpt, replace(cfg.data, split="all"), pred, progress=False) == 3
    files = sorted((pred / "lidarseg" / "test").glob("*_lidarseg.bin"))
    assert [f.name[: -len("_lidarseg.bin")] for f in files] == sorted(r.frame for r in source.refs)
    for i, ref in enumerate(source.refs):
        raw = np.fromfile(pred / "lidarseg" / "test" / f"{ref.frame}_lidarseg.bin", dtype=np.uint8)
        assert raw.size == len(source.points(i)) and raw.max() <= 31  # raw lidarseg ids, one per point
    assert evaluate("nuscenes", ns_tiny, pred, progress=False).report()["num_points"] > 0
    ft = replace(cfg, out=str(tmp_path / "ft"), init=str(ckpt), finetune_iterations=2,
                 data=replace(cfg.data, labels=str(pred)))
    assert len(ScanSource(ft.data, require_labels=True)) == 3  # predictions read back as pseudo-labels
    assert read_checkpoint(train_3d(ft, progress=False))["iteration"] == 2


def test_synlidar_scans_map_through_the_synlidar_table(tmp_path) -> None:
    rng = np.random.default_rng(6)
    pts, raw = toy_scan(rng)
    synlidar.write_points(tmp_path / "sequences/03/velodyne/000000.bin", pts)
    synlidar.write_labels(tmp_path / "sequences/03/labels/000000.label", _lut(TO_SYNLIDAR)[raw])
    cfg = tiny_cfg(tmp_path, tmp_path / "run", "data.dataset=synlidar")
    source = ScanSource(cfg.data, require_labels=True)
    got = source.labels(0, len(pts))
    expected = np.select([raw == 10, raw == 40, raw == 48, raw == 72, raw == 70], [1, 7, 8, 9, 10])
    assert np.array_equal(got, expected)


def test_train_predict_evaluate_on_simulated_semantickitti(sk_tiny, tmp_path) -> None:
    from pc2d.datasets.evaluate import evaluate

    cfg = tiny_cfg(sk_tiny, tmp_path / "run", "iterations=3")
    ckpt = train_3d(cfg, progress=False)
    assert predict_dataset(ckpt, replace(cfg.data, split="all"), tmp_path / "pred", progress=False) == 12
    assert evaluate("semantickitti", sk_tiny, tmp_path / "pred", progress=False).report()["num_points"] > 0
