"""The experiment config of ``pc2d run`` / ``pc2d demo``: which data, which presets per stage, which methods.

Each stage section names presets of that stage (``configs/<stage>/``) plus ``key=value`` overrides, so that an
experiment file stays short and every stage keeps its own typed schema. Presets live in ``configs/experiments/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from pc2d.errors import ConfigError

METHODS = ("source_only", "self_training", "pseudo_labels", "finetuned", "oracle", "oracle_scratch")
DEFAULT_METHODS = ("source_only", "self_training", "pseudo_labels", "finetuned", "oracle")
CAMERA_RENDERS = ("rgb", "intensity")  # the modalities stage (a) of the ablation may render


@dataclass
class StageSpec:
    """Presets (names in configs/<stage>/ or YAML paths) and key=value overrides of one stage's config."""

    presets: list[str] = field(default_factory=lambda: ["demo"])
    overrides: list[str] = field(default_factory=list)


@dataclass
class DataSpec:
    """A dataset of the experiment: a real root, or one written by the synthetic world (``root`` empty)."""

    dataset: str = "semantickitti"  # semantickitti | nuscenes | synlidar
    root: str = ""  # an existing dataset root; empty: simulate it into <out>/data/<role>
    simulate: StageSpec = field(default_factory=StageSpec)  # sim presets (configs/sim/) when root is empty
    train: list[str] = field(default_factory=list)  # sequences / scene names used for training (empty: split)
    val: list[str] = field(default_factory=list)  # validation sequences / scenes (target only): choose settings here
    test: list[str] = field(default_factory=list)  # held-out sequences / scenes (target only): scored once per run
    train_split: str = "train"  # named split (pc2d.datasets.splits) when `train` is empty
    val_split: str = ""  # named split when `val` is empty ("" = no validation part)
    test_split: str = "test"


@dataclass
class ModelsSpec(StageSpec):
    """The 2D ensemble: one model per modality."""

    modalities: list[str] = field(default_factory=lambda: ["intensity", "depth", "normals"])
    model: str = ""  # zoo model name (empty: the preset's)


@dataclass
class AblationSpec:
    """Switches of the paper's ablation (pseudo-label mIoU), each stage adding one ingredient."""

    stages: list[str] = field(default_factory=lambda: ["a", "b", "c", "d", "e"])
    modality: str = "intensity"  # the single modality of stages (b)-(d)
    camera_model_iterations: int = 0  # stage (a): iterations of the camera-image model (0: the 2D preset's)
    # stage (a): a pc2d 2D checkpoint of a camera-image model in the experiment's taxonomy (e.g. one trained on
    # Mapillary images) or, with camera_classes, a transformers one, instead of one trained on the source's camera
    # images; "" = train one
    camera_model: str = ""
    # the classes of a transformers camera_model (hub id or save_pretrained folder; SegFormer or Mask2Former): a
    # raw system of pc2d.taxonomy, e.g. cityscapes, whose probabilities are summed into the taxonomy's classes;
    # "" = camera_model is a pc2d checkpoint
    camera_classes: str = ""
    # what stage (a)'s camera model sees: rgb (the target scenes colourised from the target's cameras) or
    # intensity (grey in three channels: targets without camera images; the paper's, docs/paper-fidelity.md)
    camera_render: str = "rgb"
    # the first N prepared target training scenes in name order (0: all): the paper's ablation scores the first
    # 1800 scans of SemanticKITTI 08, 30 scenes of 60 scans
    max_scenes: int = 0

    def __post_init__(self) -> None:
        if self.camera_render not in CAMERA_RENDERS:
            raise ConfigError(f"ablation.camera_render must be one of {', '.join(CAMERA_RENDERS)}, "
                              f"not {self.camera_render!r}")
        if self.camera_classes and not self.camera_model:
            raise ConfigError("ablation.camera_classes names the classes of a given model: set ablation.camera_model")


@dataclass
class ExperimentConfig:
    name: str = "experiment"
    seed: int = 0
    device: str = "cpu"
    taxonomy: str = "common10"
    source: DataSpec = field(default_factory=lambda: DataSpec(dataset="nuscenes"))
    target: DataSpec = field(default_factory=DataSpec)
    prepare: StageSpec = field(default_factory=StageSpec)
    models2d: ModelsSpec = field(default_factory=ModelsSpec)
    fusion: StageSpec = field(default_factory=StageSpec)
    models3d: StageSpec = field(default_factory=StageSpec)
    methods: list[str] = field(default_factory=lambda: list(DEFAULT_METHODS))
    ablation: AblationSpec = field(default_factory=AblationSpec)
    report_scene: Optional[str] = None  # target scene shown in the report (default: the first)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.methods) - set(METHODS))
        if unknown:
            raise ConfigError(f"unknown methods {unknown}; known: {', '.join(METHODS)}")
        if self.ablation.camera_classes:  # refused now, not once the 2D models are trained
            from pc2d.taxonomy import get_mapping

            get_mapping(self.ablation.camera_classes, self.taxonomy)
