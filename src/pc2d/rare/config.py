"""Configs of the rare-class experiment: the camera dataset, the 2D (fine-)tuning runs and the experiment.

Presets: ``rare_tiny`` (tests), ``rare_demo`` (the CPU demo, <= 15 min) and
``paper`` (the paper's settings for GPU users). Stage sections that belong to other packages
(simulation, scene preparation, PC2D views, 2D model and training, fusion) are passed through as plain dicts of
overrides on top of the named preset of that stage (or of ``train_2d_defaults``), so this file does not copy
their schemas; they are checked by those schemas when the config loads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional


@dataclass
class CameraDataConfig:
    """A 2D-labelled camera dataset and how its items are resized, cropped and flipped."""

    format: str = "semantickitti"  # semantickitti | nuscenes | mapillary
    root: str = ""  # dataset root (the experiment fills it with its simulated camera world)
    sequences: list[str] = field(default_factory=list)  # semantickitti: which sequences (empty: all)
    version: str = "v1.0-mini"  # nuscenes: devkit version folder
    split: str = "training"  # mapillary: training | validation
    height: int = 512
    width: int = 1024
    scale_min: float = 1.0  # x the factor that makes the image cover the crop
    scale_max: float = 2.0
    flip: bool = True
    repeats: int = 1000  # training: virtual copies of every image, each with its own random crop and flip
    # Rare classes fill a tiny share of the pixels: this share of the training crops is placed around a random
    # pixel of one of these classes (when the image has one), like a class-balanced crop sampler.
    focus_classes: list[str] = field(default_factory=list)
    focus_prob: float = 0.5


def train_2d_defaults(backbone_lr_mult: float = 0.1, freeze_first_stage: bool = False) -> dict[str, Any]:
    """``Train2DConfig`` keys of one 2D run of the experiment (the models2d trainer): its defaults except 10,000
    iterations (paper §4.6), gradient clipping at norm 1, and no augmentation by the trainer: camera items come
    resized, cropped and flipped by the camera dataset, PC2D views as rendered."""
    return {"iterations": 10000, "freeze_first_stage": freeze_first_stage,
            "optim": {"backbone_lr_mult": backbone_lr_mult, "grad_clip": 1.0},
            "augment": {"scale_min": 1.0, "scale_max": 1.0, "flip": 0.0, "photometric_modalities": []}}


@dataclass
class WorldConfig:
    """One dataset of the experiment: simulated (a ``pc2d simulate`` call) unless ``root`` names a real one."""

    format: str = "semantickitti"  # semantickitti | nuscenes | synlidar
    root: Optional[str] = None  # an existing dataset root (real data): used as it is, nothing simulated
    preset: str = "tiny"
    seed: int = 0
    overrides: list[str] = field(default_factory=list)  # ``key=value`` of SimConfig on top of the preset
    scenes: dict[str, Any] = field(default_factory=dict)  # PrepareConfig keys for this dataset (split, sequences)


@dataclass
class ArmConfig:
    """How one arm's pseudo-labels are made: FusionConfig keys on top of ``fusion_preset`` (e.g. view counts;
    give every family, since dicts merge: ``{car: 40, conic: 0, top: 0, bottom: 0}`` for car views only)."""

    fusion: dict[str, Any] = field(default_factory=dict)


@dataclass
class RareConfig:
    """The rare-class experiment (paper §4.6): camera-only baseline vs PC2D pre-training + camera fine-tuning."""

    seed: int = 0
    device: str = "cpu"
    rare_class: str = "traffic_sign"  # class of ``taxonomy`` that has 2D labels only
    taxonomy: str = "rare"  # classes of the fine-tuned model, its pseudo-labels and the evaluation
    pretrain_taxonomy: str = "common10"  # classes of the source's 3D labels used for PC2D pre-training
    model: dict[str, Any] = field(default_factory=lambda: {"name": "segformer-b0"})  # a models2d Model2DConfig
    source: WorldConfig = field(default_factory=lambda: WorldConfig(format="nuscenes", seed=1))
    target: WorldConfig = field(default_factory=lambda: WorldConfig(format="semantickitti", seed=2))
    camera_world: WorldConfig = field(default_factory=lambda: WorldConfig(format="semantickitti", seed=3))
    camera: CameraDataConfig = field(default_factory=CameraDataConfig)
    scenes_preset: Optional[str] = "tiny"  # configs/scenes/<name>.yaml (None: defaults); colourisation is forced on
    scenes: dict[str, Any] = field(default_factory=dict)
    pc2d_preset: Optional[str] = "tiny"  # configs/pc2d/<name>.yaml: the source's PC2D views for pre-training;
    # their width, height and FOV are also those of the camera crops and of the inference views
    pc2d: dict[str, Any] = field(default_factory=dict)
    # The three 2D runs: Train2DConfig keys (models2d) on top of ``train_2d_defaults()``; the experiment sets
    # their model, taxonomy, device, start checkpoint (``init``) and crop size (the view size), and their seed
    # unless given
    pretrain: dict[str, Any] = field(default_factory=lambda: train_2d_defaults(backbone_lr_mult=1.0))
    baseline_train: dict[str, Any] = field(default_factory=lambda: train_2d_defaults(backbone_lr_mult=1.0))
    finetune: dict[str, Any] = field(default_factory=lambda: train_2d_defaults(freeze_first_stage=True))
    fusion_preset: Optional[str] = None  # configs/fusion/<name>.yaml (None: FusionConfig defaults)
    baseline: ArmConfig = field(default_factory=ArmConfig)
    method: ArmConfig = field(default_factory=ArmConfig)
    # Target sequences (SemanticKITTI) or scenes (nuScenes) scored as the validation part, where the rare settings
    # are chosen; the other prepared target scenes are the test part, scored once per run (empty: no validation)
    val: list[str] = field(default_factory=list)
    max_target_scenes: Optional[int] = None  # score the test part on its first N prepared scenes (None: all)

    def __post_init__(self) -> None:
        from pc2d.config import load_config
        from pc2d.errors import ConfigError
        from pc2d.models2d.config import Model2DConfig, Train2DConfig

        for key, schema in (("model", Model2DConfig), ("pretrain", Train2DConfig),
                            ("baseline_train", Train2DConfig), ("finetune", Train2DConfig)):
            try:
                load_config(schema, [getattr(self, key)])
            except ConfigError as e:
                raise ConfigError(f"rare config, {key}: {e}") from e
