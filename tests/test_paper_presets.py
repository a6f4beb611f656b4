"""The paper presets, loaded as users load them and checked on the objects they build (docs/paper-fidelity.md)."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch

from pc2d.config import load_config
from pc2d.models2d.config import Train2DConfig
from pc2d.models2d.zoo import build_model, hf_config

TINY_M2F = {"num_queries": 4, "decoder_layers": 2, "feature_size": 32, "mask_feature_size": 32, "hidden_dim": 32,
            "encoder_layers": 1, "dim_feedforward": 32, "encoder_feedforward_dim": 32, "num_attention_heads": 2,
            "train_num_points": 64}
TINY_SWIN = {"embed_dim": 8, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 2, 2], "window_size": 4}


def paper_2d(*overrides: str, presets: tuple[str, ...] = ("paper",)) -> Train2DConfig:
    return load_config(Train2DConfig, list(presets), list(overrides), group="models2d")


def test_paper_2d_model_is_an_imagenet_swin_with_decoders_from_scratch(tmp_path) -> None:
    """The preset names the IN-22k Swin-L backbone and no whole-model checkpoint; built with a tiny stand-in of
    that backbone (written here, no download), the encoder holds its weights and the decoders do not."""
    from transformers import SwinForImageClassification

    cfg = paper_2d()
    assert (cfg.model.name, cfg.model.pretrained) == ("mask2former-swin-large", None)
    assert cfg.model.backbone_pretrained == "microsoft/swin-large-patch4-window12-384-in22k"
    small = paper_2d().model
    small.arch, small.backbone_arch = TINY_M2F, TINY_SWIN
    torch.manual_seed(3)
    imagenet = SwinForImageClassification(hf_config(small, 11).backbone_config)
    imagenet.save_pretrained(tmp_path / "swin")
    small.backbone_pretrained = str(tmp_path / "swin")
    model = build_model(small, 11)
    encoder = model.net.model.pixel_level_module.encoder.state_dict()
    weights = imagenet.state_dict()
    assert all(torch.equal(encoder[k], weights[k]) for k in encoder if not k.startswith("hidden_states_norms"))


def test_cityscapes_model_is_an_explicit_alternative() -> None:
    cfg = paper_2d(presets=("paper", "paper_cityscapes"))
    assert cfg.model.pretrained == "facebook/mask2former-swin-large-cityscapes-semantic"
    assert cfg.model.backbone_pretrained is None
