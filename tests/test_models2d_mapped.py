"""A transformers model in Cityscapes' classes as a 2D model of the taxonomy: summed probabilities, real loading
from ``save_pretrained`` folders, and clear errors for what cannot be loaded."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from pathlib import Path

import pytest
import torch
from torch import nn

from pc2d.errors import ConfigError
from pc2d.models2d.mapped import MappedSegmenter, load_mapped_segmenter
from pc2d.models2d.zoo import predict_probs
from pc2d.taxonomy import get_mapping

from test_models2d_zoo import TINY_M2F, TINY_SWIN, TINY_SEGFORMER

# as the hub's Cityscapes models name their classes (spaces, not the taxonomy table's hyphens)
CITYSCAPES = ["road", "sidewalk", "building", "wall", "fence", "pole", "traffic light", "traffic sign", "vegetation",
              "terrain", "sky", "person", "rider", "car", "truck", "bus", "train", "motorcycle", "bicycle"]


def save_cityscapes_segformer(path: Path, labels: list[str] = CITYSCAPES) -> Path:
    """A tiny SegFormer with Cityscapes' class names, written by ``save_pretrained`` as a hub model is."""
    from transformers import SegformerConfig, SegformerForSemanticSegmentation

    torch.manual_seed(0)
    config = SegformerConfig(**TINY_SEGFORMER, num_labels=len(labels), id2label=dict(enumerate(labels)))
    SegformerForSemanticSegmentation(config).save_pretrained(path)
    return path


class Fixed(nn.Module):
    """A stand-in Cityscapes model that returns given probabilities whatever the images."""

    def __init__(self, probs: torch.Tensor):
        super().__init__()
        self.probs = probs

    def forward(self, images: torch.Tensor, normalise: bool = True) -> torch.Tensor:
        return self.probs


def test_probabilities_are_summed_per_taxonomy_class() -> None:
    probs = torch.zeros(1, 19, 1, 2)
    # pixel 0: road 1/2, sky 1/4, rider 1/8, bicycle 1/8; pixel 1: car, truck 1/4, bus, train, person 1/8,
    # vegetation, terrain 1/16 (powers of two: every sum is exact in any order)
    for pixel, shares in enumerate([{0: 0.5, 10: 0.25, 12: 0.125, 18: 0.125},
                                    {13: 0.25, 14: 0.25, 15: 0.125, 16: 0.125, 11: 0.125, 8: 0.0625, 9: 0.0625}]):
        for k, p in shares.items():
            probs[0, k, 0, pixel] = p
    model = MappedSegmenter(Fixed(probs), torch.as_tensor(get_mapping("cityscapes", "common10").lut), 11)
    out = predict_probs(model, torch.zeros(1, 3, 1, 2))
    expected = torch.zeros(1, 11, 1, 2)
    # background (sky + rider), bicycle, drivable-surface; car, truck, other-vehicle (bus + train), pedestrian,
    # terrain, vegetation
    for pixel, shares in enumerate([{0: 0.375, 2: 0.125, 7: 0.5},
                                    {1: 0.25, 4: 0.25, 5: 0.25, 6: 0.125, 9: 0.0625, 10: 0.0625}]):
        for k, p in shares.items():
            expected[0, k, 0, pixel] = p
    assert torch.equal(out, expected)
    assert torch.equal(out.sum(1), torch.ones(1, 1, 2))


def test_a_saved_segformer_loads_and_predicts_the_taxonomy(tmp_path: Path) -> None:
    model = load_mapped_segmenter(str(save_cityscapes_segformer(tmp_path / "cs")), "cityscapes", "sk19")
    probs = predict_probs(model, torch.rand(2, 3, 32, 48))
    assert probs.shape == (2, 20, 32, 48) and not model.training
    assert torch.allclose(probs.sum(1), torch.ones(2, 32, 48), atol=1e-5)
    assert torch.all(probs[:, [8, 10, 12, 16]] == 0)  # motorcyclist, parking, other_ground, trunk: no Cityscapes class


def test_a_saved_mask2former_loads_too(tmp_path: Path) -> None:
    from transformers import Mask2FormerConfig, Mask2FormerForUniversalSegmentation, SwinConfig

    torch.manual_seed(0)
    swin = SwinConfig(**TINY_SWIN, out_features=["stage1", "stage2", "stage3", "stage4"])
    config = Mask2FormerConfig(**TINY_M2F, backbone_config=swin, num_labels=19, id2label=dict(enumerate(CITYSCAPES)))
    Mask2FormerForUniversalSegmentation(config).save_pretrained(tmp_path / "m2f")
    probs = predict_probs(load_mapped_segmenter(str(tmp_path / "m2f"), "cityscapes", "common10"),
                          torch.rand(1, 3, 64, 64))
    assert probs.shape == (1, 11, 64, 64)
    assert torch.allclose(probs.sum(1), torch.ones(1, 64, 64), atol=1e-5)


def test_what_cannot_be_loaded_is_a_clear_error_naming_the_model(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="'/nowhere/cityscapes-model': no such folder"):
        load_mapped_segmenter("/nowhere/cityscapes-model", "cityscapes", "common10")
    with pytest.raises(ConfigError, match="cannot load the transformers 2D model 'nobody/no-such-cityscapes-model'"):
        load_mapped_segmenter("nobody/no-such-cityscapes-model", "cityscapes", "common10")  # offline: not cached
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="cannot load the transformers 2D model '.*empty'"):
        load_mapped_segmenter(str(tmp_path / "empty"), "cityscapes", "common10")


def test_a_model_of_other_classes_is_refused(tmp_path: Path) -> None:
    eleven = save_cityscapes_segformer(tmp_path / "eleven", CITYSCAPES[:11])
    with pytest.raises(ConfigError, match="predicts 11 classes; cityscapes has ids 0..18"):
        load_mapped_segmenter(str(eleven), "cityscapes", "common10")
    swapped = save_cityscapes_segformer(tmp_path / "swapped", [CITYSCAPES[1], CITYSCAPES[0], *CITYSCAPES[2:]])
    with pytest.raises(ConfigError, match=r"cityscapes classes in order: 0: 'sidewalk' \(not 'road'\)"):
        load_mapped_segmenter(str(swapped), "cityscapes", "common10")
    with pytest.raises(ConfigError, match="no mapping from cityscapes to ns16"):
        load_mapped_segmenter(str(eleven), "cityscapes", "ns16")
