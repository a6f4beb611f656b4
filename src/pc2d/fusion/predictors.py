"""What turns a batch of renders into per-pixel class scores: an ensemble member, or an oracle.

A member of ``Ensemble.members`` (``modality``, ``model``, ``weight``) is run as: modality images from the
render (``pc2d.render.modalities``), then ``pc2d.models2d.predict_probs``. Any member object may instead carry
its own ``predictor_for(scene, device)`` returning such a callable: ``OracleMember`` does, rendering the ground
truth (optionally corrupted) so that the fusion can be tested and measured without a trained model.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import Tensor

Predictor = Callable[[list, list], Tensor]


def member_predictor(member: Any, scene: Any, render_cfg: Any, device: torch.device, scale: float = 1.0,
                     normalise: bool = True, flip: bool = False) -> Predictor:
    """A callable ``(renders, cameras) -> (B, C, H, W)`` scores for one ensemble member on one scene (``scale``,
    ``normalise``, ``flip``: ``FusionConfig.infer_scale``, ``mask_scores`` and ``infer_flip``, see
    ``pc2d.models2d.predict_probs``)."""
    own = getattr(member, "predictor_for", None)
    if own is not None:
        return own(scene, device)
    from pc2d.models2d.zoo import predict_probs
    from pc2d.render.modalities import modality_image, point_features

    features = point_features(scene, member.modality, device)

    def predict(renders: list, cameras: list) -> Tensor:
        images = torch.stack([modality_image(r, member.modality, features, c, render_cfg.depth_max,
                                             render_cfg.normals_frame) for r, c in zip(renders, cameras)])
        return predict_probs(member.model, images, normalise, scale, flip)

    return predict


class OracleMember:
    """A fake ensemble member whose "model" returns the one-hot of the rendered ground-truth label image.

    The ground truth is the scene's raw labels mapped to ``taxonomy``: the fusion's upper bound with a perfect
    2D model. With ``noise > 0`` it imitates a 2D model's mistakes: each image is cut into ``block`` x
    ``block`` pixel tiles and each tile is, with probability ``noise``, relabelled to one random class; errors
    are spatially coherent within a view and independent across views, seeded by (seed, scene name).
    """

    def __init__(self, taxonomy: str, noise: float = 0.0, block: int = 16, seed: int = 0, weight: float = 1.0):
        from pc2d.taxonomy import get_system

        self.taxonomy = taxonomy
        self.num_classes = get_system(taxonomy).num_classes
        self.noise, self.block, self.seed = float(noise), int(block), int(seed)
        self.modality, self.weight = "oracle", float(weight)

    def ground_truth(self, scene: Any) -> np.ndarray:
        """(N,) int64 internal ids of the scene's raw labels (unknown raw ids -> 0)."""
        from pc2d.taxonomy import get_mapping

        return get_mapping(scene.dataset, self.taxonomy)(np.asarray(scene.labels), unknown="ignore")

    def predictor_for(self, scene: Any, device: torch.device) -> Predictor:
        """One-hot (optionally corrupted) ground-truth label images of ``scene``'s renders."""
        from pc2d.render.modalities import label_image

        labels = torch.as_tensor(self.ground_truth(scene), dtype=torch.int64, device=device)
        generator = torch.Generator().manual_seed(self.seed * 1_000_003 + zlib.crc32(scene.name.encode()))

        def predict(renders: list, cameras: list) -> Tensor:
            images = torch.stack([label_image(r, labels) for r in renders])
            if self.noise > 0:
                images = self._corrupt(images, generator)
            return torch.nn.functional.one_hot(images, self.num_classes).permute(0, 3, 1, 2).float()

        return predict

    def _corrupt(self, images: Tensor, generator: torch.Generator) -> Tensor:
        B, H, W = images.shape
        th, tw = -(-H // self.block), -(-W // self.block)
        hit = torch.rand(B, th, tw, generator=generator) < self.noise
        wrong = torch.randint(0, self.num_classes, (B, th, tw), generator=generator)
        hit, wrong = (_tiles_to_pixels(t, self.block, H, W).to(images.device) for t in (hit, wrong))
        return torch.where(hit, wrong, images)


def _tiles_to_pixels(tiles: Tensor, block: int, height: int, width: int) -> Tensor:
    """(B, th, tw) per-tile values -> (B, H, W) per-pixel values."""
    return tiles.repeat_interleave(block, 1).repeat_interleave(block, 2)[:, :height, :width]
