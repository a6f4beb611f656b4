"""A 2D model trained in another class system (an off-the-shelf Cityscapes model), predicting a taxonomy.

Stage (a) of the ablation applies a camera-image model from elsewhere to renders. ``MappedSegmenter`` stands
where a ``Segmenter2D`` does at inference (``predict_probs``, an ensemble ``Member``): its score of a taxonomy
class is the sum of the model's scores of the classes that ``pc2d.taxonomy`` maps to it (e.g. ``cityscapes`` ->
``common10``), so classes the taxonomy lacks (sky, building) go to class 0. The network is a transformers
SegFormer or Mask2Former loaded with ``from_pretrained`` from a ``save_pretrained`` folder or a hub id; both
models' image processors normalise with ImageNet's mean and std, as ``Segmenter2D`` does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from pc2d.errors import ConfigError
from pc2d.models2d.zoo import Segmenter2D, network_class

KINDS = ("segformer", "mask2former")


def map_scores(scores: torch.Tensor, lut: torch.Tensor, num_classes: int) -> torch.Tensor:
    """(B, num_classes, H, W): per taxonomy class, the sum of the (B, C, H, W) ``scores`` of the classes that
    ``lut`` (C,) maps to it."""
    out = scores.new_zeros((scores.shape[0], num_classes, *scores.shape[2:]))
    return out.index_add_(1, lut, scores)


class MappedSegmenter(nn.Module):
    """A ``Segmenter2D`` in another class system whose scores are summed into the taxonomy's classes."""

    def __init__(self, model: Segmenter2D, lut: torch.Tensor, num_classes: int):
        super().__init__()
        self.model = model
        # in the state dict, so that the mapping is part of the ensemble's identity (pseudo-label fingerprints)
        self.register_buffer("lut", torch.as_tensor(lut, dtype=torch.int64))
        self.num_classes = num_classes

    def forward(self, images: torch.Tensor, normalise: bool = True) -> torch.Tensor:
        """(B, K, H, W) taxonomy scores of images in [0, 1] (``normalise``: see ``Segmenter2D.forward``)."""
        return map_scores(self.model(images, normalise=normalise), self.lut, self.num_classes)


def load_mapped_segmenter(source: str, classes: str, taxonomy: str) -> MappedSegmenter:
    """The transformers model ``source`` whose classes are the raw system ``classes``, mapped to ``taxonomy``;
    on the CPU in eval mode."""
    from pc2d.taxonomy import get_mapping, get_raw_system, get_system

    lut = get_mapping(classes, taxonomy).lut
    net = _pretrained_network(source)
    _check_labels(source, net.config, get_raw_system(classes).names, classes)
    return MappedSegmenter(Segmenter2D(net), torch.as_tensor(lut), get_system(taxonomy).num_classes).eval()


def _pretrained_network(source: str) -> nn.Module:
    """The SegFormer or Mask2Former of ``source`` (folder or hub id); a failure is a ``ConfigError`` naming it."""
    from transformers import AutoConfig

    if not Path(source).exists() and (source.startswith((".", "/", "~")) or source.count("/") > 1):
        raise ConfigError(f"2D model {source!r}: no such folder (a save_pretrained folder or a hub id)")
    try:
        config = AutoConfig.from_pretrained(source)
        if config.model_type in KINDS:
            return network_class(config.model_type).from_pretrained(source, config=config)
    except (OSError, ValueError) as e:  # unknown hub id, not cached offline, no config or weights in the folder
        raise ConfigError(f"cannot load the transformers 2D model {source!r} (a save_pretrained folder, or a hub id "
                          f"online or in the local cache): {str(e).strip().splitlines()[0]}") from e
    raise ConfigError(f"2D model {source!r} is a {config.model_type!r} model; supported: {', '.join(KINDS)}")


def _check_labels(source: str, config: Any, names: dict[int, str], classes: str) -> None:
    """The model's outputs must be the classes of ``classes`` in their order, or every pixel would be mapped as
    another class; labels a config leaves unnamed (``LABEL_i``) are taken on trust."""
    from pc2d.taxonomy import name_key

    if sorted(names) != list(range(config.num_labels)):
        raise ConfigError(f"2D model {source!r} predicts {config.num_labels} classes; {classes} has ids "
                          f"{min(names)}..{max(names)} ({len(names)} classes)")
    wrong = [f"{i}: {config.id2label[i]!r} (not {names[i]!r})" for i in range(config.num_labels)
             if config.id2label[i] != f"LABEL_{i}" and name_key(config.id2label[i]) != name_key(names[i])]
    if wrong:
        raise ConfigError(f"2D model {source!r} does not predict the {classes} classes in order: "
                          f"{'; '.join(wrong[:3])}")
