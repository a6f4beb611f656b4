"""The rare class never reaches the source's PC2D labels: its raw ids are removed before pre-training."""

import numpy as np
import pytest

from pc2d.config import load_config
from pc2d.errors import DataError
from pc2d.pc2d_datasets.config import PC2DConfig
from pc2d.pc2d_datasets.dataset import PC2DDataset, load_scene_tensors
from pc2d.rare.experiment import check_no_rare, rare_raw_ids, remove_rare
from pc2d.scenes.scene import Scene, write_scene
from toy_scene import toy_arrays


def test_rare_raw_ids_per_dataset() -> None:
    assert rare_raw_ids("semantickitti", "sk19", "traffic_sign").tolist() == [81]
    assert rare_raw_ids("semantickitti", "common10", "traffic_sign").tolist() == [81]  # by raw name
    assert rare_raw_ids("synlidar", "sk19", "traffic_sign").tolist() == [23]
    assert rare_raw_ids("nuscenes", "common10", "traffic_sign").tolist() == []  # signs are static.manmade
    assert rare_raw_ids("semantickitti", "sk19", "road_marking").tolist() == []


def _scene_with_sign(root) -> Scene:
    arrays = toy_arrays(spacing=0.3)
    pole = arrays["labels"] == 80
    sign = pole & (arrays["points"][:, 2] > 1.0)  # the top of the pole is a sign plate
    arrays["labels"] = np.where(sign, 81, arrays["labels"]).astype(np.int32)
    meta = {"dataset": "semantickitti", "name": "toy", "scans": [f"{i:06d}" for i in range(len(arrays["poses"]))]}
    return write_scene(root / "toy", arrays, meta)


def test_source_pc2d_labels_never_hold_the_rare_class(tmp_path) -> None:
    scene = _scene_with_sign(tmp_path / "orig")
    n_sign = int((np.asarray(scene.labels) == 81).sum())
    assert n_sign > 0
    assert int((load_scene_tensors(scene, "intensity", "sk19").labels == 19).sum()) == n_sign
    with pytest.raises(DataError, match="rare class 'traffic_sign'"):
        check_no_rare([scene.root], "sk19", "traffic_sign")

    rare_ids = rare_raw_ids("semantickitti", "sk19", "traffic_sign")
    clean_dir = remove_rare(scene.root, tmp_path / "clean" / "toy", rare_ids)
    clean = Scene.load(clean_dir)
    assert clean.name == "toy" and clean.meta["removed_points"] == n_sign
    assert not (np.asarray(clean.labels) == 81).any()
    kept = np.asarray(scene.labels) != 81
    assert np.array_equal(np.asarray(clean.labels)[kept], np.asarray(scene.labels)[kept])
    assert (np.asarray(clean.labels)[~kept] == 0).all()
    assert np.array_equal(np.asarray(clean.points), np.asarray(scene.points))
    check_no_rare([clean_dir], "sk19", "traffic_sign")

    cfg = load_config(PC2DConfig, ["tiny"], group="pc2d")
    views = PC2DDataset([clean_dir], "intensity", "sk19", cfg, "train", seed=0)
    labels = np.stack([views[i]["label"].numpy() for i in range(len(views))])
    assert not (labels == 19).any()
    assert (labels == 18).any() or (labels == 9).any()  # the views do see the scene (road, pole)
