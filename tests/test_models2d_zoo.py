"""The 2D zoo: official sizes, tiny models' outputs and losses, pretrained loading from a saved checkpoint."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest
import torch
import torch.nn.functional as F

from pc2d.errors import ConfigError
from pc2d.models2d.config import Model2DConfig
from pc2d.losses import balanced_weights, lovasz_softmax
from pc2d.models2d.zoo import (SEGFORMER, SWIN, ZOO, build_segmenter, hf_config, mask_targets,
                               predict_probs)

TINY_SEGFORMER = {"hidden_sizes": [8, 16, 32, 64], "depths": [1, 1, 1, 1], "num_attention_heads": [1, 1, 2, 2],
                  "decoder_hidden_size": 32}
TINY_M2F = {"num_queries": 6, "decoder_layers": 3, "feature_size": 32, "mask_feature_size": 32, "hidden_dim": 32,
            "encoder_layers": 1, "dim_feedforward": 64, "encoder_feedforward_dim": 64, "num_attention_heads": 2,
            "train_num_points": 256}
TINY_SWIN = {"embed_dim": 8, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 2, 2], "window_size": 4}


def tiny_segformer(num_classes: int = 11) -> torch.nn.Module:
    torch.manual_seed(0)
    return build_segmenter(Model2DConfig("segformer-b0", arch=TINY_SEGFORMER), num_classes)


def tiny_mask2former(num_classes: int = 11) -> torch.nn.Module:
    torch.manual_seed(0)
    return build_segmenter(Model2DConfig("mask2former-swin-tiny", arch=TINY_M2F, backbone_arch=TINY_SWIN), num_classes)


def lite(num_classes: int = 11, pretrained: str | None = None) -> torch.nn.Module:
    torch.manual_seed(0)
    return build_segmenter(Model2DConfig("efficientnet-lite0", arch={"decoder_width": 16}, pretrained=pretrained),
                       num_classes)


def test_zoo_lists_every_model() -> None:
    assert ZOO == ("segformer-b0", "segformer-b1", "segformer-b2", "segformer-b3", "segformer-b4", "segformer-b5",
                   "mask2former-swin-tiny", "mask2former-swin-small", "mask2former-swin-base",
                   "mask2former-swin-large", "efficientnet-lite0")


def test_official_segformer_sizes() -> None:
    b0, b5 = hf_config(Model2DConfig("segformer-b0"), 11), hf_config(Model2DConfig("segformer-b5"), 11)
    assert (b0.hidden_sizes, b0.depths, b0.decoder_hidden_size, b0.num_labels) == ([32, 64, 160, 256], [2, 2, 2, 2], 256, 11)
    assert (b5.hidden_sizes, b5.depths, b5.decoder_hidden_size) == ([64, 128, 320, 512], [3, 6, 40, 3], 768)
    assert [SEGFORMER[f"segformer-b{i}"]["depths"][2] for i in range(6)] == [2, 2, 6, 18, 27, 40]
    assert b0.semantic_loss_ignore_index == 255


def test_mask2former_config_is_the_papers() -> None:
    c = hf_config(Model2DConfig("mask2former-swin-large"), 20)
    assert (c.num_queries, c.decoder_layers, c.num_labels, c.ignore_value) == (100, 10, 20, 255)  # 10 = 9 layers + init
    sw = c.backbone_config
    assert (sw.embed_dim, sw.depths, sw.num_heads, sw.window_size) == (192, [2, 2, 18, 2], [6, 12, 24, 48], 12)
    assert sw.out_features == ["stage1", "stage2", "stage3", "stage4"]
    assert SWIN["mask2former-swin-tiny"]["depths"] == [2, 2, 6, 2]


def test_unknown_model_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown 2D model 'segformer-b9'"):
        build_segmenter(Model2DConfig("segformer-b9"), 11)


def test_segformer_probabilities_at_input_resolution() -> None:
    model = tiny_segformer()
    model.train()
    probs = predict_probs(model, torch.rand(2, 3, 32, 64))
    assert probs.shape == (2, 11, 32, 64)
    assert torch.allclose(probs.sum(dim=1), torch.ones(2, 32, 64), atol=1e-5)
    assert model.training  # predict_probs restores the mode it found
    loss = model(torch.rand(2, 3, 32, 64), torch.randint(0, 11, (2, 32, 64)))
    assert loss.ndim == 0 and torch.isfinite(loss)


def test_flip_averages_the_scores_with_those_of_the_mirrored_images_mirrored_back() -> None:
    model = tiny_segformer()
    images = torch.rand(2, 3, 32, 64)
    for scale in (1.0, 1.5):
        plain = predict_probs(model, images, scale=scale)
        mirrored = predict_probs(model, images.flip(-1), scale=scale).flip(-1)
        assert not torch.allclose(plain, mirrored, atol=1e-4)  # the model is no mirror-symmetric function
        assert torch.allclose(predict_probs(model, images, scale=scale, flip=True), (plain + mirrored) / 2,
                              atol=1e-6)
    symmetric = torch.cat([images[..., :32], images[..., :32].flip(-1)], dim=-1)  # a mirror-symmetric image
    both = predict_probs(model, symmetric, flip=True)
    assert torch.allclose(both, both.flip(-1), atol=1e-6)


def test_segformer_loss_ignores_the_ignore_label() -> None:
    model = tiny_segformer()
    images = torch.rand(1, 3, 32, 64)
    labels = torch.full((1, 32, 64), 3)
    ignored = labels.clone()
    ignored[:, :, 32:] = 255
    probs = predict_probs(model, images)[0]
    expected = -(probs[3, :, :32].clamp_min(1e-12).log()).mean()  # CE over the kept half only
    model.eval()
    with torch.no_grad():
        assert torch.allclose(model(images, ignored), expected, atol=2e-3)


def test_class_balanced_loss_weights_the_rare_class_up() -> None:
    model = tiny_segformer()
    model.eval()
    images = torch.rand(1, 3, 32, 64)
    labels = torch.zeros((1, 32, 64), dtype=torch.long)
    labels[:, :4, :4] = 5  # a rare class: 16 of 2048 pixels
    probs = predict_probs(model, images)[0]
    nll = -probs.clamp_min(1e-12).log()
    w = balanced_weights(labels, 11, 255)
    rare, common = labels[0] == 5, labels[0] == 0
    expected = (w[5] * nll[5][rare].sum() + w[0] * nll[0][common].sum()) / (w[5] * 16 + w[0] * 2032)
    model.class_balance = True
    with torch.no_grad():
        assert torch.allclose(model(images, labels), expected, atol=2e-3)


def test_lovasz_term_adds_the_batch_lovasz_softmax_of_the_upsampled_logits() -> None:
    model = tiny_segformer()
    model.eval()
    images = torch.rand(2, 3, 32, 64)
    labels = torch.randint(0, 11, (2, 32, 64))
    labels[0, :8] = 255  # ignored pixels take part in neither term
    with torch.no_grad():
        plain = model(images, labels)
        logits = F.interpolate(model.net(pixel_values=(images - model.mean) / model.std).logits, size=(32, 64),
                               mode="bilinear", align_corners=False)
        lovasz = lovasz_softmax(logits.permute(0, 2, 3, 1).reshape(-1, 11), labels.reshape(-1), 255)
        model.lovasz_weight = 0.5
        assert torch.allclose(model(images, labels), plain + 0.5 * lovasz, atol=1e-5)
    assert 0 < float(lovasz) < 1


def test_mask_targets_one_mask_per_present_class() -> None:
    labels = torch.tensor([[[0, 2, 2], [255, 5, 5]], [[1, 1, 1], [1, 1, 1]]])
    masks, classes = mask_targets(labels, 255)
    assert classes[0].tolist() == [0, 2, 5] and classes[1].tolist() == [1]
    assert masks[0].tolist() == [[[1, 0, 0], [0, 0, 0]], [[0, 1, 1], [0, 0, 0]], [[0, 0, 0], [0, 1, 1]]]
    assert masks[1].shape == (1, 2, 3) and masks[1].sum() == 6


def test_mask2former_loss_and_semantic_probabilities() -> None:
    model = tiny_mask2former()
    images, labels = torch.rand(2, 3, 32, 64), torch.randint(0, 11, (2, 32, 64))
    loss = model(images, labels)
    loss.backward()
    assert loss.ndim == 0 and torch.isfinite(loss)
    assert model.net.class_predictor.weight.grad is not None
    probs = predict_probs(model, images)
    assert probs.shape == (2, 11, 32, 64)
    assert torch.allclose(probs.sum(dim=1), torch.ones(2, 32, 64), atol=1e-4)
    assert probs.min() >= 0


def test_pretrained_weights_load_with_a_new_head(tmp_path) -> None:
    source = tiny_segformer(num_classes=5)
    source.net.save_pretrained(tmp_path / "hf")
    cfg = Model2DConfig("segformer-b0", pretrained=str(tmp_path / "hf"), arch=TINY_SEGFORMER)
    model = build_segmenter(cfg, 11)
    encoder = {k: v for k, v in source.net.state_dict().items() if k.startswith("segformer.")}
    loaded = model.net.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in encoder.items())
    assert model.net.decode_head.classifier.weight.shape[0] == 11  # new head for the taxonomy
    same = build_segmenter(Model2DConfig("segformer-b0", pretrained=str(tmp_path / "hf"), arch=TINY_SEGFORMER), 5)
    assert all(torch.equal(same.net.state_dict()[k], v) for k, v in source.net.state_dict().items())


def test_missing_pretrained_weights_are_a_config_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match="cannot load pretrained 2D weights"):
        build_segmenter(Model2DConfig("segformer-b0", pretrained=str(tmp_path / "nothing")), 11)


def test_lite_encoder_is_efficientnet_lite0_and_loads_a_weight_file(tmp_path) -> None:
    """The encoder's parameters are EfficientNet-Lite0's (stem 32, 16 blocks, stride-4..32 taps of 24, 40, 112,
    320 channels); a state dict in the weight file's names (head tensors included) loads into it exactly."""
    from pc2d.models2d.litenet import LiteEncoder

    model = lite()
    enc = model.net.encoder
    assert len(enc._blocks) == 16 and enc.out_channels == [24, 40, 112, 320]
    # EfficientNet-Lite0 has 4,652,008 parameters; less its head (1x1 conv to 1280, BN, 1000-way classifier):
    assert sum(p.numel() for p in enc.parameters()) == 2_958_848
    feats = enc(torch.rand(1, 3, 64, 128))
    assert [tuple(f.shape[-2:]) for f in feats] == [(16, 32), (8, 16), (4, 8), (2, 4)]
    torch.manual_seed(1)
    other = LiteEncoder()
    state = {**other.state_dict(), "_conv_head.weight": torch.zeros(1280, 320, 1, 1), "_fc.bias": torch.zeros(1000)}
    torch.save(state, tmp_path / "lite0.pth")
    loaded = lite(pretrained=str(tmp_path / "lite0.pth"))
    assert all(torch.equal(a, b) for a, b in zip(loaded.net.encoder.state_dict().values(), other.state_dict().values()))
    probs = predict_probs(loaded, torch.rand(2, 3, 64, 128))
    assert probs.shape == (2, 11, 64, 128) and torch.allclose(probs.sum(1), torch.ones(2, 64, 128), atol=1e-5)


def test_lite_imagenet_weights_come_from_the_installed_package() -> None:
    from pc2d.models2d.litenet import imagenet_weights_path

    path = imagenet_weights_path()
    state = torch.load(path, map_location="cpu", weights_only=True)
    model = lite(pretrained="imagenet")
    assert torch.equal(model.net.encoder._conv_stem.weight, state["_conv_stem.weight"])


def test_lite_refuses_a_foreign_weight_file(tmp_path) -> None:
    torch.save({"conv.weight": torch.zeros(3, 3)}, tmp_path / "other.pth")
    with pytest.raises(ConfigError, match="not an EfficientNet-Lite0 state dict"):
        lite(pretrained=str(tmp_path / "other.pth"))
    with pytest.raises(ConfigError, match="cannot load"):
        lite(pretrained=str(tmp_path / "missing.pth"))


def tiny_swin_checkpoint(path, seed: int = 1, embed_dim: int = 8) -> dict[str, torch.Tensor]:
    """An "ImageNet" Swin classifier of the tiny backbone's shape, saved with save_pretrained; its weights."""
    from transformers import SwinConfig, SwinForImageClassification

    torch.manual_seed(seed)
    net = SwinForImageClassification(SwinConfig(**{**TINY_SWIN, "embed_dim": embed_dim}, num_labels=7))
    net.save_pretrained(path)
    return {k: v for k, v in net.state_dict().items() if k.startswith("swin.")}


def test_swin_backbone_loads_alone_with_decoders_from_scratch(tmp_path) -> None:
    """The authors' initialisation: ImageNet Swin weights in the encoder, pixel and transformer decoders as a
    model from scratch builds them (same seed, same values), the stage output norms new."""
    saved = tiny_swin_checkpoint(tmp_path / "swin")
    torch.manual_seed(0)
    cfg = Model2DConfig("mask2former-swin-tiny", arch=TINY_M2F, backbone_arch=TINY_SWIN,
                        backbone_pretrained=str(tmp_path / "swin"))
    model = build_segmenter(cfg, 11)
    scratch = tiny_mask2former()
    encoder = model.net.model.pixel_level_module.encoder.state_dict()
    loaded = [k for k in encoder if k in saved]
    assert len(loaded) > 20 and all(torch.equal(encoder[k], saved[k]) for k in loaded)
    assert not torch.equal(encoder["swin.embeddings.patch_embeddings.projection.weight"],
                           scratch.net.model.pixel_level_module.encoder.state_dict()[
                               "swin.embeddings.patch_embeddings.projection.weight"])
    rest = {k: v for k, v in model.net.state_dict().items() if not k.startswith("model.pixel_level_module.encoder")}
    ref = scratch.net.state_dict()
    assert rest and all(torch.equal(v, ref[k]) for k, v in rest.items())


def test_swin_backbone_loads_from_a_state_dict_file(tmp_path) -> None:
    saved = tiny_swin_checkpoint(tmp_path / "swin")
    torch.save({"state_dict": saved}, tmp_path / "swin.pth")
    model = build_segmenter(Model2DConfig("mask2former-swin-tiny", arch=TINY_M2F, backbone_arch=TINY_SWIN,
                                      backbone_pretrained=str(tmp_path / "swin.pth")), 11)
    encoder = model.net.model.pixel_level_module.encoder.state_dict()
    assert all(torch.equal(encoder[k], v) for k, v in saved.items() if k in encoder)


def test_a_backbone_of_another_size_or_nowhere_is_a_config_error(tmp_path) -> None:
    tiny_swin_checkpoint(tmp_path / "wide", embed_dim=16)
    cfg = Model2DConfig("mask2former-swin-tiny", arch=TINY_M2F, backbone_arch=TINY_SWIN,
                        backbone_pretrained=str(tmp_path / "wide"))
    with pytest.raises(ConfigError, match="does not fit the 8-wide Swin"):
        build_segmenter(cfg, 11)
    with pytest.raises(ConfigError, match="cannot load the Swin backbone"):
        build_segmenter(Model2DConfig("mask2former-swin-tiny", arch=TINY_M2F, backbone_arch=TINY_SWIN,
                                  backbone_pretrained=str(tmp_path / "nothing")), 11)
    with pytest.raises(ConfigError, match="needs a mask2former-swin"):
        build_segmenter(Model2DConfig("segformer-b0", arch=TINY_SEGFORMER, backbone_pretrained=str(tmp_path / "wide")), 11)


def test_lovasz_weight_is_refused_for_mask2former_and_below_zero() -> None:
    from pc2d.models2d.config import Train2DConfig
    from pc2d.models2d.train import lovasz_weight

    assert lovasz_weight(Train2DConfig(lovasz_weight=0.5), tiny_segformer()) == 0.5
    assert lovasz_weight(Train2DConfig(), tiny_mask2former()) == 0.0
    for weight, model in ((1.0, tiny_mask2former()), (-0.1, tiny_segformer())):
        with pytest.raises(ConfigError, match="lovasz_weight"):
            lovasz_weight(Train2DConfig(lovasz_weight=weight), model)
