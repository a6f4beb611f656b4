"""Fine-tuning on a pseudo-label tree keeps each class's most confident points (data.pseudo_top_p)."""

from pathlib import Path

import numpy as np
import pytest

from pc2d.config import load_config
from pc2d.datasets import semantickitti as sk
from pc2d.errors import DataError
from pc2d.models3d.config import Train3DConfig
from pc2d.models3d.data import ScanSource
from pc2d.taxonomy import get_mapping


def write_tree(root: Path, pseudo: Path, confidences: list[np.ndarray], ids: list[np.ndarray]) -> None:
    """A dataset of scans with one point per pseudo-label, and the pseudo-label tree `pc2d pseudo-label` writes."""
    inverse = get_mapping("semantickitti", "common10").inverse
    for i, (conf, internal) in enumerate(zip(confidences, ids)):
        frame = f"{i:06d}"
        sk.write_points(root / "sequences/00/velodyne" / f"{frame}.bin", np.zeros((len(internal), 4), np.float32))
        sk.write_prediction(pseudo, "00", frame, inverse[internal])
        for folder, values in (("pseudo_internal", internal.astype(np.int16)), ("pseudo_confidence", conf)):
            (pseudo / "sequences/00" / folder).mkdir(parents=True, exist_ok=True)
            np.save(pseudo / "sequences/00" / folder / f"{frame}.npy", values)


def source(root: Path, pseudo: Path, top_p: float) -> ScanSource:
    cfg = load_config(Train3DConfig, ["tiny"], [f"data.root={root}", f"data.labels={pseudo}",
                                                f"data.pseudo_top_p={top_p}"], group="models3d")
    return ScanSource(cfg.data, require_labels=True)


def one_scan_batches(tmp_path: Path) -> list[str]:
    """Overrides for batches of the one scan under ``tmp_path`` as it is (no augmentation), in 10 cm voxels."""
    return [f"data.root={tmp_path / 'data'}", f"data.labels={tmp_path / 'pseudo'}", "batch_size=1",
            "augment.flip=false", "augment.rotate_deg=0", "augment.scale=[1,1]", "augment.translate_std=0",
            "data.voxel_size=0.1"]


def test_top_p_keeps_the_most_confident_half_of_every_class_over_all_scans(tmp_path) -> None:
    # class 1 (car): confidences 0.2..0.9 over two scans; class 7 (road): 0.5, 0.6; class 0 stays ignored
    conf = [np.array([0.2, 0.9, 0.5, 0.99, 0.3], np.float32), np.array([0.4, 0.6, 0.8, 0.7], np.float32)]
    ids = [np.array([1, 1, 7, 0, 1]), np.array([1, 7, 1, 1])]
    write_tree(tmp_path / "data", tmp_path / "pseudo", conf, ids)
    src = source(tmp_path / "data", tmp_path / "pseudo", 0.5)
    # car confidences 0.2, 0.9, 0.3, 0.4, 0.8, 0.7: median 0.55 -> keep 0.9, 0.8, 0.7; road 0.5, 0.6 -> keep >= 0.55
    assert src.labels(0, 5).tolist() == [0, 1, 0, 0, 0]
    assert src.labels(1, 4).tolist() == [0, 7, 1, 1]
    assert source(tmp_path / "data", tmp_path / "pseudo", 0.0).labels(0, 5).tolist() == [1, 1, 7, 0, 1]


def test_top_p_names_a_missing_confidence_file(tmp_path) -> None:
    write_tree(tmp_path / "data", tmp_path / "pseudo", [np.ones(3, np.float32)], [np.array([1, 7, 7])])
    (tmp_path / "pseudo/sequences/00/pseudo_confidence/000000.npy").unlink()
    with pytest.raises(DataError, match="pseudo_confidence/000000.npy"):
        source(tmp_path / "data", tmp_path / "pseudo", 0.5)


def test_pseudo_weight_confidence_weights_each_voxel_by_its_points_mean_confidence(tmp_path) -> None:
    """data.pseudo_weight=confidence: the batch carries per-voxel weights, the mean confidence of its points;
    without it, no weights (the plain loss)."""
    from pc2d.models3d.data import TrainBatches

    conf = [np.array([0.2, 0.6, 0.9], np.float32)]
    write_tree(tmp_path / "data", tmp_path / "pseudo", conf, [np.array([1, 1, 7])])
    xyz = np.array([[1.0, 1.0, 0.0], [1.01, 1.01, 0.0], [3.0, 3.0, 0.0]], np.float32)  # first two share a voxel
    sk.write_points(tmp_path / "data/sequences/00/velodyne/000000.bin", np.c_[xyz, np.ones(3, np.float32)])
    overrides = one_scan_batches(tmp_path)
    cfg = load_config(Train3DConfig, ["tiny"], [*overrides, "data.pseudo_weight=confidence"], group="models3d")
    batch = TrainBatches(ScanSource(cfg.data, require_labels=True), cfg)[0]
    order = np.argsort(batch["labels"])
    assert batch["labels"][order].tolist() == [1, 7]
    assert batch["weights"][order].tolist() == pytest.approx([0.4, 0.9])
    plain = load_config(Train3DConfig, ["tiny"], overrides, group="models3d")
    assert "weights" not in TrainBatches(ScanSource(plain.data, require_labels=True), plain)[0]


def test_pseudo_target_distribution_gives_each_voxel_its_points_mean_distribution(tmp_path) -> None:
    """data.pseudo_target=distribution: the batch carries per-voxel targets, the mean of its labelled points'
    fused distributions with class 0 dropped and renormalised; an ignored point (label 0) adds nothing."""
    from pc2d.models3d.data import TrainBatches

    write_tree(tmp_path / "data", tmp_path / "pseudo", [np.ones(4, np.float32)], [np.array([1, 1, 7, 0])])
    xyz = np.array([[1.0, 1.0, 0.0], [1.01, 1.01, 0.0], [3.0, 3.0, 0.0], [1.02, 1.0, 0.0]], np.float32)
    sk.write_points(tmp_path / "data/sequences/00/velodyne/000000.bin", np.c_[xyz, np.ones(4, np.float32)])
    dist = np.zeros((4, 11), np.float16)
    dist[0, [0, 1, 2]] = [0.5, 0.25, 0.25]  # car, half of it background: renormalised to 0.5 / 0.5
    dist[1, [1, 7]] = [0.5, 0.5]
    dist[2, [7, 8]] = [0.75, 0.25]
    dist[3, [0, 3]] = [0.6, 0.4]  # label 0 (the vote's background won): ignored, though it shares voxel 1
    (tmp_path / "pseudo/sequences/00/pseudo_distribution").mkdir(parents=True)
    np.save(tmp_path / "pseudo/sequences/00/pseudo_distribution/000000.npy", dist)
    overrides = one_scan_batches(tmp_path)
    cfg = load_config(Train3DConfig, ["tiny"], [*overrides, "data.pseudo_target=distribution"], group="models3d")
    batch = TrainBatches(ScanSource(cfg.data, require_labels=True), cfg)[0]
    order = np.argsort(batch["labels"])
    assert batch["labels"][order].tolist() == [1, 7]
    want = np.zeros((2, 11))
    want[0, [1, 2, 7]] = [0.5, 0.25, 0.25]  # the mean of (car 0.5, class 2 0.5) and (car 0.5, road 0.5)
    want[1, [7, 8]] = [0.75, 0.25]
    assert batch["targets"][order] == pytest.approx(want)
    plain = load_config(Train3DConfig, ["tiny"], overrides, group="models3d")
    assert "targets" not in TrainBatches(ScanSource(plain.data, require_labels=True), plain)[0]
    np.save(tmp_path / "pseudo/sequences/00/pseudo_distribution/000000.npy", dist[:3])
    with pytest.raises(DataError, match=r"000000.npy.*shape \(3, 11\), the scan has 4 points"):
        TrainBatches(ScanSource(cfg.data, require_labels=True), cfg)[0]
    (tmp_path / "pseudo/sequences/00/pseudo_distribution/000000.npy").unlink()
    with pytest.raises(DataError, match="pseudo_distribution/000000.npy.*fusion.write_distributions"):
        TrainBatches(ScanSource(cfg.data, require_labels=True), cfg)[0]
