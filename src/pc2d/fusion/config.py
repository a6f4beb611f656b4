"""The pseudo-labelling config (``pc2d pseudo-label``): one dataclass, YAML presets under ``configs/fusion/``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from pc2d.errors import ConfigError
from pc2d.runtime import check_amp

OCCLUSION = ("mesh", "zbuffer", "none")
LABEL_FROM = ("scores", "votes")
CONFIDENCE = ("share", "background_lead")
MASK_SCORES = ("normalised", "mmseg")


@dataclass
class FusionConfig:
    """How rendered views, 2D predictions and the occlusion test become per-point pseudo-labels."""

    # Inference views per pose family (paper §4.2: 250 each; the authors' config: car 400, top 100,
    # bottom 100, conic 400). Views are drawn by pc2d.views.placement.sample_views, seeded per scene.
    counts: dict[str, int] = field(default_factory=lambda: {"car": 250, "conic": 250, "top": 250, "bottom": 250})
    # Overrides of pc2d.views.placement.PlacementConfig (FOV, ranges; top/bottom altitude 15 m at inference
    # unless set here) and of pc2d.render.config.RenderConfig (point size, encodings). The image size, field of
    # view and point drawing (pc2d_datasets.config.VIEW_KEYS) come from the 2D ensemble's checkpoints: setting
    # one to another value is refused (pseudo_label.with_trained_views); an ensemble that records none (an
    # oracle) takes them from here.
    placement: dict[str, Any] = field(default_factory=dict)
    render: dict[str, Any] = field(default_factory=dict)
    seed: int = 0  # views of a scene are seeded by (seed, scene name): same views on any rank
    batch_size: int = 8  # views per model forward pass
    # 2D inference on the renders resized by this factor, the scores resized back to the render (the authors'
    # mmseg test pipeline feeds 1024x512 renders at 2048x1024: 2.0)
    infer_scale: float = 1.0
    # and averaged with their mirror images' scores, mirrored back (mmseg's flip test-time augmentation, which the
    # authors' config defines but does not use: off)
    infer_flip: bool = False
    # Mask2Former's per-view scores: normalised over classes per pixel (every view and pixel weighs 1), or
    # mmseg = sum_q softmax(class) x sigmoid(mask) as mmseg's head returns them, the authors' accumulated values
    # (a pixel that no query claims weighs less). Per-pixel models (SegFormer, lite) give softmax either way.
    mask_scores: str = "normalised"
    # 2D inference precision (pc2d.runtime): auto = bf16/fp16 on CUDA, fp32 on the CPU; bf16 also
    # autocasts on the CPU (1.5x faster SegFormer-b0 inference, benchmarks/amp2d.py); bf16-native = bf16 where
    # the device computes it natively, fp32 elsewhere; none = fp32 everywhere
    amp: str = "auto"
    # per-view culling by cubic cells of this size (m) before rendering / back-projection; 0 = off (same
    # results). 2 m: 10M-point canyon views 5% faster than 4 m; the per-view test is one plane check per cell
    cull_cell: float = 2.0
    # Back-projection: a point takes the scores of the pixel it projects into when its camera depth lies in
    # [near, far] and it passes the occlusion test depth <= D(pixel) + delta (paper §4.2: [1, 30] m, 0.5 m).
    near: float = 1.0
    far: float = 30.0
    delta: float = 0.5
    occlusion: str = "mesh"  # mesh (ray-cast surfel mesh, the paper's OCL) | zbuffer | none (ablation)
    mesh_voxel: float = 0.1  # surfel mesh: one square surfel per occupied voxel of this size (m)
    mesh_splat: float = 1.0  # surfel half-size in voxels (1.0 overlaps neighbours: no cracks)
    zbuffer_fill: int = 5  # zbuffer: window (pixels) of the depth closing that fills holes (1 = none)
    # Fusion.
    label_from: str = "scores"  # scores: argmax of summed scores (paper); votes: argmax of hard vote counts
    # Per-point confidence, by which fine-tuning keeps each class's most confident pseudo-labels: share = the
    # winner's share of the scores; background_lead (beyond the paper) = the label's share minus class 0's (the
    # unmapped classes: buildings, poles), so that selection skips the buildings that a 2D vote calls car or
    # vegetation (pc2d.fusion.voting)
    confidence: str = "share"
    fill_unseen_k: int = 0  # > 0: unseen points take the fused scores of their k nearest seen points
    smooth_k: int = 0  # > 0 (beyond the paper): kNN smoothing of the normalised scores in 3D over k neighbours
    smooth_radius: float = 0.3  # smoothing: neighbours farther than this (m) are ignored
    smooth_self: float = 1.0  # smoothing: weight of the point itself relative to each neighbour
    # Beyond the paper (pc2d.fusion.objects): > 0 = the points labelled with a thing class are grouped into objects
    # (connected cells of this size, m) and each object's points take its most scored thing class; 0 = off
    object_voxel: float = 0.0
    # Beyond the paper (pc2d.fusion.prior): weight w in [0, 1) of a 3D model's class distribution in every seen
    # point's fused one, as xMUDA averages its 2D and 3D softmax; 0 = the 2D vote alone (the paper). The model is
    # prior_checkpoint (`pc2d run` gives it the experiment's source-only model).
    prior_weight: float = 0.0
    prior_checkpoint: Optional[str] = None
    taxonomy: Optional[str] = None  # None = the ensemble's taxonomy
    # The ensemble members that vote, by modality (empty: all, the paper's MMods). Beyond the paper: the demo
    # leaves out a member that drags the vote down on the validation sequence.
    modalities: list[str] = field(default_factory=list)
    # Beyond the paper: also write each scan's fused class distributions (``pseudo_distribution``, float16, one
    # row per point), which fine-tuning on distributions instead of labels reads (models3d data.pseudo_target);
    # `pc2d run` turns it on when the fine-tuning asks for them. Off: the labels and confidences alone.
    write_distributions: bool = False
    nuscenes_all_sweeps: bool = False  # nuScenes: write lidarseg files for every sweep, not only key frames
    nuscenes_split: str = "train"  # nuScenes: the <split> folder of lidarseg/<split>/<token>_lidarseg.bin

    def __post_init__(self) -> None:
        if self.occlusion not in OCCLUSION:
            raise ConfigError(f"fusion.occlusion must be one of {OCCLUSION}, got {self.occlusion!r}")
        if self.label_from not in LABEL_FROM:
            raise ConfigError(f"fusion.label_from must be one of {LABEL_FROM}, got {self.label_from!r}")
        if self.mask_scores not in MASK_SCORES:
            raise ConfigError(f"fusion.mask_scores must be one of {MASK_SCORES}, got {self.mask_scores!r}")
        if self.infer_scale <= 0:
            raise ConfigError(f"fusion.infer_scale must be > 0, got {self.infer_scale}")
        if self.confidence not in CONFIDENCE:
            raise ConfigError(f"fusion.confidence must be one of {CONFIDENCE}, got {self.confidence!r}")
        if not 0 <= self.prior_weight < 1:
            raise ConfigError(f"fusion.prior_weight must be in [0, 1), got {self.prior_weight}")
        if not 0 <= self.near < self.far:
            raise ConfigError(f"fusion needs 0 <= near < far, got near={self.near} far={self.far}")
        check_amp(self.amp, "fusion.amp")
        if self.batch_size < 1 or self.zbuffer_fill < 1:
            raise ConfigError("fusion.batch_size and zbuffer_fill must be >= 1")
        bad = {k: v for k, v in self.counts.items() if int(v) < 0}
        if bad:
            raise ConfigError(f"fusion.counts must be >= 0, got {bad}")
        self._check_ranges()

    def _check_ranges(self) -> None:
        """Sizes and neighbour counts that would reach Open3D/torch as a crash or an empty result, and the
        placement/render overrides, checked by their own configs."""
        from pc2d.config import check_section
        from pc2d.render.config import RenderConfig
        from pc2d.views.placement import PlacementConfig

        for key, positive in (("cull_cell", False), ("delta", False), ("mesh_voxel", True), ("mesh_splat", True),
                              ("fill_unseen_k", False), ("smooth_k", False), ("smooth_radius", True),
                              ("smooth_self", False), ("object_voxel", False)):
            value = getattr(self, key)
            if value < 0 or (positive and value == 0):
                raise ConfigError(f"fusion.{key}={value} must be {'> 0' if positive else '>= 0'}")
        check_section(PlacementConfig, self.placement, "fusion.placement")
        check_section(RenderConfig, self.render, "fusion.render")
