"""2D checkpoints reload with weights_only=True into identical models; bad files are clear errors; ensembles."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest
import torch
import yaml

from pc2d.errors import DataError
from pc2d.models2d.checkpoint import load_segmenter, save_checkpoint
from pc2d.models2d.ensemble import (MemberSpec, class_weights_from_val, load_ensemble, read_ensemble_file,
                                     write_ensemble_file)
from pc2d.models2d.zoo import predict_probs
from test_models2d_zoo import lite, tiny_mask2former, tiny_segformer


@pytest.mark.parametrize("make", [tiny_segformer, tiny_mask2former, lite], ids=["segformer", "mask2former", "lite"])
def test_checkpoint_reloads_with_weights_only_and_identical_outputs(tmp_path, make) -> None:
    model = make()
    images = torch.rand(2, 3, 32, 64)
    save_checkpoint(tmp_path / "m.pt", model, {"taxonomy": "common10", "modality": "depth", "iteration": 7})
    torch.load(tmp_path / "m.pt", weights_only=True)  # plain tensors and primitives only
    loaded, meta = load_segmenter(tmp_path / "m.pt")
    assert meta == {"taxonomy": "common10", "modality": "depth", "iteration": 7}
    assert not loaded.training and loaded.kind == model.kind and loaded.num_classes == 11
    assert torch.equal(predict_probs(loaded, images), predict_probs(model, images))


def test_truncated_and_foreign_checkpoints_are_data_errors(tmp_path) -> None:
    save_checkpoint(tmp_path / "m.pt", tiny_segformer(), {})
    data = (tmp_path / "m.pt").read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"cut\.pt: not a readable 2D checkpoint"):
        load_segmenter(tmp_path / "cut.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x00not a checkpoint" * 10)
    with pytest.raises(DataError, match="not a readable 2D checkpoint"):
        load_segmenter(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(DataError, match="not a pc2d 2D checkpoint"):
        load_segmenter(tmp_path / "other.pt")
    with pytest.raises(DataError, match="2D checkpoint not found"):
        load_segmenter(tmp_path / "missing.pt")


def test_ensemble_file_round_trip_and_load(tmp_path) -> None:
    for modality in ("intensity", "depth"):
        save_checkpoint(tmp_path / "run" / modality / "checkpoint.pt", tiny_segformer(),
                        {"taxonomy": "common10", "modality": modality})
    members = [MemberSpec("intensity", "segformer-b0", str(tmp_path / "run/intensity/checkpoint.pt"), 1.0),
               MemberSpec("depth", "segformer-b0", str(tmp_path / "run/depth/checkpoint.pt"), 0.5)]
    path = tmp_path / "run" / "ensemble.yaml"
    write_ensemble_file(path, "common10", members)
    assert yaml.safe_load(path.read_text()) == {"taxonomy": "common10", "members": [
        {"modality": "intensity", "model": "segformer-b0", "checkpoint": "intensity/checkpoint.pt", "weight": 1.0},
        {"modality": "depth", "model": "segformer-b0", "checkpoint": "depth/checkpoint.pt", "weight": 0.5}]}
    assert read_ensemble_file(path)[1][1] == MemberSpec("depth", "segformer-b0", "depth/checkpoint.pt", 0.5)
    ens = load_ensemble(path, "cpu")
    assert ens.taxonomy == "common10"
    assert [(m.modality, m.weight, m.model.num_classes) for m in ens.members] == [("intensity", 1.0, 11), ("depth", 0.5, 11)]


def test_ensemble_errors_name_the_file(tmp_path) -> None:
    save_checkpoint(tmp_path / "i.pt", tiny_segformer(num_classes=4), {"modality": "intensity"})
    bad = tmp_path / "e.yaml"
    bad.write_text("taxonomy: common10\nmembers:\n  - {modality: intensity, checkpoint: i.pt}\n")
    with pytest.raises(DataError, match=r"i\.pt: model predicts 4 classes, taxonomy 'common10' has 11"):
        load_ensemble(bad)
    bad.write_text("taxonomy: common10\nmembers:\n  - {modality: lidar}\n")
    with pytest.raises(DataError, match=r"e\.yaml: unknown modality 'lidar'"):
        read_ensemble_file(bad)
    bad.write_text("taxonomy: common10\nmembers:\n  - {modality: depth}\n")
    with pytest.raises(DataError, match="member 'depth' has no checkpoint"):
        load_ensemble(bad)
    bad.write_text("members: []\n")
    with pytest.raises(DataError, match="non-empty 'members'"):
        read_ensemble_file(bad)


def test_member_class_weights_share_each_class_by_validation_iou() -> None:
    # class 0 (never scored) and class 2 (no member recognises it) keep 1; each class's weights sum to 3
    weights = class_weights_from_val([[None, 0.2, 0.0, 0.6], [None, 0.6, 0.0, 0.0], [None, 0.2, 0.0, 0.0]])
    assert weights == [[1.0, 0.6, 1.0, 3.0], [1.0, 1.8, 1.0, 0.0], [1.0, 0.6, 1.0, 0.0]]


def test_ensemble_file_keeps_class_weights_and_checks_their_length(tmp_path) -> None:
    save_checkpoint(tmp_path / "i.pt", tiny_segformer(), {"modality": "intensity"})
    path = tmp_path / "e.yaml"
    write_ensemble_file(path, "common10", [MemberSpec("intensity", checkpoint=str(tmp_path / "i.pt"),
                                                      class_weights=[0.5] * 11)])
    assert load_ensemble(path).members[0].class_weights == [0.5] * 11
    write_ensemble_file(path, "common10", [MemberSpec("intensity", checkpoint=str(tmp_path / "i.pt"),
                                                      class_weights=[0.5] * 3)])
    with pytest.raises(DataError, match="has 3 class_weights, taxonomy 'common10' has 11 classes"):
        load_ensemble(path)
