"""The 3D stage reads nuScenes (devkit) and SynLiDAR scans with the taxonomy applied, and writes nuScenes lidarseg
predictions that it can read back as pseudo-labels."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pc2d.datasets import nuscenes as ns
from pc2d.datasets import synlidar
from pc2d.models3d.checkpoint import read_checkpoint
from pc2d.models3d.data import ScanSource
from pc2d.models3d.predict import predict_dataset
from pc2d.models3d.train import train_3d
from test_models3d_train import tiny_cfg, toy_scan

# SemanticKITTI raw id of the toy scans -> nuScenes lidarseg id / SynLiDAR id
TO_NUSCENES = {10: 17, 40: 24, 48: 26, 72: 27, 70: 30}
TO_SYNLIDAR = {10: 1, 40: 8, 48: 9, 72: 22, 70: 20}


def _lut(table: dict[int, int]) -> np.ndarray:
    lut = np.zeros(256, dtype=np.int64)
    lut[list(table)] = list(table.values())
    return lut


@pytest.fixture(scope="module")
def toy_nuscenes(tmp_path_factory) -> Path:
    """One scene of 3 sweeps (key frames 0 and 2), intensities on nuScenes' 0..255 scale."""
    root = tmp_path_factory.mktemp("toy_ns")
    rng = np.random.default_rng(5)
    sweeps = []
    for i in range(3):
        pts, raw = toy_scan(rng)
        five = np.c_[pts[:, :3], pts[:, 3] * 255.0, np.zeros(len(pts))].astype(np.float32)
        pose = np.eye(4)
        pose[0, 3] = 2.0 * i
        key = i != 1
        sweeps.append(ns.NuSweep(five, pose, 1_000_000 + 50_000 * i, key,
                                 _lut(TO_NUSCENES)[raw].astype(np.uint8) if key else None))
    ns.write_nuscenes(root, [ns.NuScene("scene-0001", "boston-seaport", np.eye(4), sweeps)])
    return root


def test_nuscenes_key_frames_train_predict_and_read_back(toy_nuscenes, tmp_path) -> None:
    cfg = tiny_cfg(toy_nuscenes, tmp_path / "run", "data.dataset=nuscenes", "iterations=2", "batch_size=1")
    source = ScanSource(cfg.data, require_labels=True)
    assert len(source) == 2  # the two key frames
    pts = source.points(0)
    labels = source.labels(0, len(pts))
    assert pts.shape[1] == 4 and pts[:, 3].max() > 1.0  # raw 0..255 intensity
    assert set(np.unique(labels)) == {1, 7, 8, 9, 10}  # car, drivable, sidewalk, terrain, vegetation
    ckpt = train_3d(cfg, progress=False)
    pred = tmp_path / "pred"
    assert predict_dataset(ckpt, replace(cfg.data, split="all"), pred, progress=False) == 2
    files = sorted((pred / "lidarseg" / "test").glob("*_lidarseg.bin"))
    assert [f.name[:-len("_lidarseg.bin")] for f in files] == sorted(r.frame for r in source.refs)
    for f, ref in zip(files, sorted(source.refs, key=lambda r: r.frame)):
        raw = np.fromfile(f, dtype=np.uint8)
        assert raw.size == len(source.points(source.refs.index(ref)))
        assert set(np.unique(raw)) <= set(TO_NUSCENES.values()) | {14, 21, 23, 2, 15}  # raw lidarseg ids
    ft = replace(cfg, out=str(tmp_path / "ft"), init=str(ckpt), data=replace(cfg.data, labels=str(pred)))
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
