"""Starting a 2D run from another model: a new class head for another taxonomy, the first backbone stage frozen.

Paper §4.6: the PC2D-pretrained model is fine-tuned on 2D-labelled camera images with the first Swin block
frozen, so that the low-level filters learnt on point-cloud views stay as they are while the rest adapts to
the new classes. ``Train2DConfig.init`` names the checkpoint a run starts from and
``Train2DConfig.freeze_first_stage`` freezes that stage; the trainer (``models2d.train``) applies both.
"""

from __future__ import annotations

import copy
import logging

from torch import nn

from pc2d.models2d.config import Train2DConfig
from pc2d.models2d.zoo import Segmenter2D, build_segmenter, network_class

log = logging.getLogger(__name__)


def first_stage(model: Segmenter2D) -> list[nn.Module]:
    """The modules of the first backbone stage: SegFormer ``stages[0]`` (patch embedding, blocks, norm);
    EfficientNet-Lite0: stem and stride-4 blocks;
    Swin: the patch embedding, ``layers[0]`` and the norm of stage 1's output (mmseg ``frozen_stages=1``)."""
    if model.kind == "segformer":
        return [model.net.segformer.stages[0]]
    if model.kind == "lite-seg":  # EfficientNet-Lite0: the stem and the blocks up to the stride-4 features
        enc = model.net.encoder
        return [enc._conv_stem, enc._bn0, *enc._blocks[:enc.taps[1] + 1]]
    backbone = model.backbone()
    swin = backbone.swin if hasattr(backbone, "swin") else backbone
    return [swin.embeddings, swin.encoder.layers[0], backbone.hidden_states_norms["stage1"]]


def freeze_first_stage(model: Segmenter2D) -> list[str]:
    """Switch off gradients of the first backbone stage; returns the frozen parameter names."""
    frozen = {id(p) for m in first_stage(model) for p in m.parameters()}
    names = []
    for name, p in model.named_parameters():
        if id(p) in frozen:
            p.requires_grad_(False)
            names.append(name)
    return names


def train_mode(model: Segmenter2D, frozen: bool) -> None:
    """Training mode, with a ``frozen`` first stage kept in eval mode: no dropout or drop-path, and BatchNorm
    statistics untouched, so that its weights and buffers end exactly as they started."""
    model.train()
    if frozen:
        for m in first_stage(model):
            m.eval()


def with_num_classes(model: Segmenter2D, num_classes: int) -> Segmenter2D:
    """The same network with a ``num_classes`` head: every tensor whose shape still fits is kept, the class
    head (and anything else sized by the class count) starts fresh."""
    if model.num_classes == num_classes:
        return model
    config = copy.deepcopy(model.net.config)
    config.num_labels = num_classes
    new = Segmenter2D(network_class(config.model_type)(config))
    old = model.state_dict()
    state = new.state_dict()
    kept = {k: v for k, v in old.items() if k in state and state[k].shape == v.shape}
    state.update(kept)
    new.load_state_dict(state)
    log.info("new %d-class head: %d of %d tensors kept", num_classes, len(kept), len(state))
    return new


def start_model(cfg: Train2DConfig, num_classes: int) -> tuple[Segmenter2D, str]:
    """(model, zoo name) a run starts from: the checkpoint ``cfg.init`` (head resized to ``num_classes``) or a
    fresh ``cfg.model``; the first stage frozen with ``cfg.freeze_first_stage``."""
    from pc2d.models2d.checkpoint import load_segmenter

    if cfg.init:
        model, meta = load_segmenter(cfg.init)
        model, name = with_num_classes(model, num_classes), str(meta.get("model", cfg.model.name))
    else:
        model, name = build_segmenter(cfg.model, num_classes), cfg.model.name
    if cfg.freeze_first_stage:
        freeze_first_stage(model)
    return model, name
