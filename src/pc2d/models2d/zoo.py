"""The 2D model zoo: SegFormer b0-b5 and Mask2Former with a Swin backbone (tiny..large) on transformers, and
``efficientnet-lite0`` (an ImageNet-pretrained EfficientNet-Lite0 with an all-MLP decoder, ``litenet.py``) for
CPU runs that need a pretrained encoder offline.

Every model is wrapped in ``Segmenter2D``, which owns the ImageNet normalisation (inputs are images in [0, 1]),
turns the network's outputs into per-pixel class probabilities at the input resolution, and computes the
training loss from a label map. Models build from a config alone (no network); ``pretrained`` loads weights
with ``from_pretrained`` from a local folder or a hub id when the user has them, and ``backbone_pretrained``
loads only Mask2Former's Swin encoder (an ImageNet checkpoint), the pixel and transformer decoders staying
from scratch, as the authors trained (docs/paper-fidelity.md, "2D model").
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from pc2d.errors import ConfigError
from pc2d.losses import balanced_weights, lovasz_softmax
from pc2d.models2d.config import Model2DConfig

log = logging.getLogger(__name__)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)

_SEGFORMER_WIDE = [64, 128, 320, 512]
SEGFORMER = {  # official MiT-b0..b5 encoders (hidden sizes, depths) and decoder widths
    "segformer-b0": {"hidden_sizes": [32, 64, 160, 256], "depths": [2, 2, 2, 2], "decoder_hidden_size": 256},
    "segformer-b1": {"hidden_sizes": _SEGFORMER_WIDE, "depths": [2, 2, 2, 2], "decoder_hidden_size": 256},
    "segformer-b2": {"hidden_sizes": _SEGFORMER_WIDE, "depths": [3, 4, 6, 3], "decoder_hidden_size": 768},
    "segformer-b3": {"hidden_sizes": _SEGFORMER_WIDE, "depths": [3, 4, 18, 3], "decoder_hidden_size": 768},
    "segformer-b4": {"hidden_sizes": _SEGFORMER_WIDE, "depths": [3, 8, 27, 3], "decoder_hidden_size": 768},
    "segformer-b5": {"hidden_sizes": _SEGFORMER_WIDE, "depths": [3, 6, 40, 3], "decoder_hidden_size": 768},
}
SWIN = {  # the authors' mmseg Swin backbones (docs/paper-fidelity.md, "2D model")
    "mask2former-swin-tiny": {"embed_dim": 96, "depths": [2, 2, 6, 2], "num_heads": [3, 6, 12, 24], "window_size": 7},
    "mask2former-swin-small": {"embed_dim": 96, "depths": [2, 2, 18, 2], "num_heads": [3, 6, 12, 24], "window_size": 7},
    "mask2former-swin-base": {"embed_dim": 128, "depths": [2, 2, 18, 2], "num_heads": [4, 8, 16, 32],
                              "window_size": 12, "image_size": 384},
    "mask2former-swin-large": {"embed_dim": 192, "depths": [2, 2, 18, 2], "num_heads": [6, 12, 24, 48],
                               "window_size": 12, "image_size": 384},
}
MASK2FORMER = {"num_queries": 100, "decoder_layers": 10}  # 10 in transformers = 9 masked-attention layers
LITE = ("efficientnet-lite0",)
ZOO = tuple(SEGFORMER) + tuple(SWIN) + LITE
PER_PIXEL_KINDS = ("segformer", "lite-seg")  # networks whose logits are per-pixel class scores


def label_ignore_value() -> int:
    """The label-image value that means "no label here" (documented by the renderer; 255 by default)."""
    try:
        from pc2d.render import modalities
    except ImportError:
        return 255
    return int(getattr(modalities, "IGNORE_LABEL", 255))


def hf_config(cfg: Model2DConfig, num_classes: int) -> Any:
    """The transformers config of a zoo model with ``num_classes`` outputs (class 0 included)."""
    from transformers import Mask2FormerConfig, SegformerConfig, SwinConfig

    ignore = label_ignore_value()
    if cfg.name in LITE:
        from pc2d.models2d.litenet import LiteSegConfig

        return LiteSegConfig(**{**cfg.arch, "num_labels": num_classes, "semantic_loss_ignore_index": ignore})
    if cfg.name in SEGFORMER:
        return SegformerConfig(**{**SEGFORMER[cfg.name], "semantic_loss_ignore_index": ignore, **cfg.arch,
                                  "num_labels": num_classes})
    if cfg.name in SWIN:
        swin = SwinConfig(**{**SWIN[cfg.name], "drop_path_rate": 0.3,
                             "out_features": ["stage1", "stage2", "stage3", "stage4"], **cfg.backbone_arch})
        return Mask2FormerConfig(**{**MASK2FORMER, "ignore_value": ignore, **cfg.arch, "backbone_config": swin,
                                    "num_labels": num_classes})
    raise ConfigError(f"unknown 2D model {cfg.name!r}; known: {', '.join(ZOO)}")


def network_class(model_type: str) -> type:
    """The transformers model class of a config's ``model_type``."""
    from transformers import Mask2FormerForUniversalSegmentation, SegformerForSemanticSegmentation

    from pc2d.models2d.litenet import LiteSegNet

    classes = {"segformer": SegformerForSemanticSegmentation, "mask2former": Mask2FormerForUniversalSegmentation,
               "lite-seg": LiteSegNet}
    if model_type not in classes:
        raise ConfigError(f"unsupported transformers model type {model_type!r}; known: {', '.join(classes)}")
    return classes[model_type]


def build_segmenter(cfg: Model2DConfig, num_classes: int) -> "Segmenter2D":
    """Build a zoo model from its config; with ``cfg.pretrained`` set, load those weights (new head if needed)."""
    config = hf_config(cfg, num_classes)
    cls = network_class(config.model_type)
    if cfg.pretrained and config.model_type == "lite-seg":
        from pc2d.models2d.litenet import load_encoder_weights

        net = cls(config)
        load_encoder_weights(net, cfg.pretrained)
    elif cfg.pretrained:
        net = _from_pretrained(cls, cfg.pretrained, config)
    else:
        net = cls(config)
    if cfg.backbone_pretrained:
        if config.model_type != "mask2former" or cfg.pretrained:
            raise ConfigError("model.backbone_pretrained loads a Swin backbone into a Mask2Former built from "
                              f"scratch: it needs a mask2former-swin-* model and pretrained=null (got {cfg.name!r}, "
                              f"pretrained={cfg.pretrained!r})")
        load_swin_backbone(net.model.pixel_level_module.encoder, cfg.backbone_pretrained)
    return Segmenter2D(net)


# Output norms of the four stages that Mask2Former adds to Swin: not in ImageNet checkpoints (new, as in mmseg)
NEW_BACKBONE_KEYS = "hidden_states_norms."
WRAPPER_PREFIXES = ("backbone.", "model.pixel_level_module.encoder.")  # Swin inside another model


def load_swin_backbone(encoder: nn.Module, source: str) -> None:
    """Load ImageNet Swin weights into ``encoder`` (a transformers ``SwinBackbone``) from a ``save_pretrained``
    folder or hub id (``SwinModel``, ``SwinForImageClassification``, ``SwinBackbone``), or from a file holding a
    state dict in transformers' Swin naming. Every Swin tensor must load: another size is a ``ConfigError``."""
    own = encoder.state_dict()
    state = _state_dict_file(source) if Path(source).is_file() else _hub_state_dict(type(encoder), source,
                                                                                    encoder.config)
    wanted = [k for k in own if not k.startswith(NEW_BACKBONE_KEYS)]
    missing = [k for k in wanted if k not in state]
    wrong = [k for k in wanted if k in state and state[k].shape != own[k].shape]
    if missing or wrong:
        raise ConfigError(f"Swin backbone {source!r} does not fit the {encoder.config.embed_dim}-wide Swin with "
                          f"depths {encoder.config.depths}: {len(missing)} tensors missing, {len(wrong)} of another "
                          f"shape (e.g. {(missing + wrong)[0]})")
    encoder.load_state_dict({k: state[k] for k in wanted}, strict=False)
    log.info("%s: %d Swin backbone tensors loaded, %d new (stage output norms)", source, len(wanted),
             len(own) - len(wanted))


def _hub_state_dict(cls: type, source: str, config: Any) -> dict[str, torch.Tensor]:
    """The tensors that ``from_pretrained`` really found in ``source`` (not the ones it initialised)."""
    try:
        net, info = cls.from_pretrained(source, config=config, ignore_mismatched_sizes=True,
                                        output_loading_info=True)
    except (OSError, ValueError) as e:
        raise ConfigError(f"cannot load the Swin backbone {source!r}: {e} "
                          "(set model.backbone_pretrained=null to train it from scratch)") from e
    absent = set(info["missing_keys"]) | {k if isinstance(k, str) else k[0] for k in info["mismatched_keys"]}
    return {k: v for k, v in net.state_dict().items() if k not in absent}


def _state_dict_file(path: str) -> dict[str, torch.Tensor]:
    """A state dict from a ``.safetensors`` or torch file in ``SwinBackbone``'s names (``swin.*``): a wrapper's
    prefix is stripped, and a bare ``SwinModel``'s keys get ``swin.``. mmseg's own Swin naming is not read."""
    if path.endswith(".safetensors"):
        from safetensors.torch import load_file

        state = load_file(path)
    else:
        state = torch.load(path, map_location="cpu", weights_only=True)
        state = state.get("state_dict", state)
    out = {}
    for key, value in state.items():
        key = next((key[len(p):] for p in WRAPPER_PREFIXES if key.startswith(p)), key)
        out[key if key.startswith(("swin.", NEW_BACKBONE_KEYS)) else f"swin.{key}"] = value
    return out


def _from_pretrained(cls: type, source: str, config: Any) -> nn.Module:
    """Load ``source`` into the architecture of ``config``; the class head is re-initialised when it differs."""
    try:
        net, info = cls.from_pretrained(source, config=config, ignore_mismatched_sizes=True, output_loading_info=True)
    except (OSError, ValueError) as e:
        raise ConfigError(f"cannot load pretrained 2D weights {source!r}: {e} "
                          "(set model.pretrained=null to train from scratch)") from e
    loaded = len(net.state_dict()) - len(info["missing_keys"]) - len(info["mismatched_keys"])
    if loaded <= 0:
        raise ConfigError(f"pretrained weights {source!r} share no parameter with {config.model_type}")
    if info["missing_keys"] or info["mismatched_keys"]:
        log.warning("%s: %d tensors loaded, %d new, %d re-initialised (shape mismatch)", source, loaded,
                    len(info["missing_keys"]), len(info["mismatched_keys"]))
    return net


class Segmenter2D(nn.Module):
    """A transformers segmentation network behind one interface: images in [0, 1] in, probabilities out.

    ``forward(images)`` returns (B, C, H, W) class probabilities at the input resolution;
    ``forward(images, labels)`` returns the training loss (so that DDP wraps one call).
    """

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net
        self.class_balance = False  # SegFormer loss: weight classes by 1/sqrt(pixel count) of each batch
        self.lovasz_weight = 0.0  # SegFormer loss: plus this weight times the batch's Lovász-softmax
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    @property
    def kind(self) -> str:
        """``segformer``, ``mask2former`` or ``lite-seg``."""
        return self.net.config.model_type

    @property
    def num_classes(self) -> int:
        return self.net.config.num_labels

    @property
    def ignore_index(self) -> int:
        """Label value excluded from the loss (the config's ``semantic_loss_ignore_index`` / ``ignore_value``)."""
        c = self.net.config
        return c.semantic_loss_ignore_index if self.kind in PER_PIXEL_KINDS else c.ignore_value

    def backbone(self) -> nn.Module:
        """The image encoder (trained with the backbone learning-rate multiplier)."""
        encoders = {"segformer": lambda: self.net.segformer, "lite-seg": lambda: self.net.encoder,
                    "mask2former": lambda: self.net.model.pixel_level_module.encoder}
        return encoders[self.kind]()

    def forward(self, images: torch.Tensor, labels: torch.Tensor | None = None, normalise: bool = True
                ) -> torch.Tensor:
        """Class scores at the input resolution, or the loss with ``labels``. ``normalise=False`` keeps
        Mask2Former's semantic scores as mmseg's head returns them (not summing to 1 over classes)."""
        x = (images - self.mean) / self.std
        per_pixel = self.kind in PER_PIXEL_KINDS
        if labels is not None:
            return self._segformer_loss(x, labels) if per_pixel else self._mask2former_loss(x, labels)
        scores = self._segformer_probs(x) if per_pixel else self._mask2former_scores(x, normalise)
        return F.interpolate(scores, size=images.shape[-2:], mode="bilinear", align_corners=False)

    def _segformer_probs(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(pixel_values=x).logits.float().softmax(dim=1)

    def _mask2former_scores(self, x: torch.Tensor, normalise: bool) -> torch.Tensor:
        """Semantic scores sum_q softmax(class_q)[:-1] * sigmoid(mask_q), with ``normalise`` over classes per
        pixel."""
        out = self.net(pixel_values=x)
        cls = out.class_queries_logits.float().softmax(dim=-1)[..., :-1]  # drop "no object"
        masks = out.masks_queries_logits.float().sigmoid()
        scores = torch.einsum("bqc,bqhw->bchw", cls, masks)
        return scores / scores.sum(dim=1, keepdim=True).clamp_min(1e-6) if normalise else scores

    def _segformer_loss(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        logits = self.net(pixel_values=x).logits
        logits = F.interpolate(logits, size=labels.shape[-2:], mode="bilinear", align_corners=False)
        weight = balanced_weights(labels, logits.shape[1], self.ignore_index) if self.class_balance else None
        loss = F.cross_entropy(logits.float(), labels, weight=weight, ignore_index=self.ignore_index)
        if self.lovasz_weight <= 0:
            return loss
        pixels = logits.permute(0, 2, 3, 1).reshape(-1, logits.shape[1])
        return loss + self.lovasz_weight * lovasz_softmax(pixels, labels.reshape(-1), self.ignore_index)

    def _mask2former_loss(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        mask_labels, class_labels = mask_targets(labels, self.ignore_index)
        return self.net(pixel_values=x, mask_labels=mask_labels, class_labels=class_labels).loss


def mask_targets(labels: torch.Tensor, ignore_index: int) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """Per image: one binary mask per class present (ignored pixels in none) and the class ids of the masks."""
    masks, classes = [], []
    for lab in labels:
        present = torch.unique(lab)
        present = present[present != ignore_index]
        masks.append((lab.unsqueeze(0) == present.view(-1, 1, 1)).float())
        classes.append(present)
    return masks, classes


def predict_probs(model: nn.Module, images: torch.Tensor, normalise: bool = True, scale: float = 1.0,
                  flip: bool = False) -> torch.Tensor:
    """Per-pixel class scores (B, C, H, W) at the input resolution, without gradients, in eval mode.

    ``scale`` != 1 runs the model on the images resized by that factor and resizes the scores back (bilinear),
    as mmseg's test pipeline does (the authors: 1024x512 renders fed at 2048x1024); ``flip`` averages the scores
    with those of the mirrored images mirrored back (mmseg's flip test-time augmentation, which the training's
    random flip makes a second opinion of the same model); ``normalise`` see ``Segmenter2D.forward``."""
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            probs = _scaled_probs(model, images, normalise, scale)
            if flip:
                probs = (probs + _scaled_probs(model, images.flip(-1), normalise, scale).flip(-1)) / 2
            return probs
    finally:
        model.train(was_training)


def _scaled_probs(model: nn.Module, images: torch.Tensor, normalise: bool, scale: float) -> torch.Tensor:
    """The model's scores of ``images`` fed at ``scale``, at the images' resolution."""
    if scale == 1.0:
        return model(images, normalise=normalise)
    big = F.interpolate(images, scale_factor=scale, mode="bilinear", align_corners=False)
    return F.interpolate(model(big, normalise=normalise), size=images.shape[-2:], mode="bilinear",
                         align_corners=False)
