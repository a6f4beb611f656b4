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


def test_fine_tuning_batches_mix_in_labelled_source_scans(sk_tiny, ns_tiny, tmp_path) -> None:
    """With mix.share 0.5 every fine-tuning batch of 2 holds one target scan and one labelled source scan (its
    own taxonomy mapping); with share 0 the batches are exactly those of a run without the option."""
    import pytest

    from pc2d.errors import ConfigError
    from pc2d.models3d.config import validate
    from pc2d.models3d.data import TrainBatches, mix_source

    base = tiny_cfg(sk_tiny, tmp_path / "run", "batch_size=2", "init=some.pt")
    target = ScanSource(base.data, require_labels=True)
    assert mix_source(base) is None  # off by default
    mixed_cfg = replace(base, mix=replace(base.mix, share=0.5, dataset="nuscenes", root=str(ns_tiny)))
    mixed = mix_source(mixed_cfg)
    assert mixed is not None and mixed.cfg.dataset == "nuscenes" and mixed.cfg.voxel_size == base.data.voxel_size
    assert mix_source(replace(mixed_cfg, init="")) is None  # pre-training never mixes
    assert validate(mixed_cfg) is mixed_cfg
    with pytest.raises(ConfigError, match="mix.root"):
        validate(replace(mixed_cfg, mix=replace(mixed_cfg.mix, root="")))
    plain, both = TrainBatches(target, base), TrainBatches(target, mixed_cfg, mix=mixed)
    n = len(target)
    for it in range(6):  # without mixing: the permutation stream of a run without the option
        assert plain.indices(it) == [(0, int(np.random.default_rng([0, s // n]).permutation(n)[s % n]))
                                     for s in (2 * it, 2 * it + 1)]
        assert [p for p, _ in both.indices(it)] == [0, 1]
    seen = {i for it in range(len(mixed)) for p, i in both.indices(it) if p == 1}
    assert seen == set(range(len(mixed)))  # an epoch of the mixed-in scans covers each once
    batch = both[0]
    assert batch["batch_size"] == 2
    _, i = both.indices(0)[1]
    second = batch["coords"][:, 0] == 1
    source_ids = set(np.unique(mixed.labels(i, len(mixed.points(i)))).tolist())
    assert second.any() and set(np.unique(batch["labels"][second]).tolist()) <= source_ids
