"""The presets that ship inside the package (``src/pc2d/configs/<group>/<name>.yaml``): which schema each group
fills and how to load any of them by name, so that a test (and a user) can load every one of them.

How presets compose (``pc2d.config.load_config``): the dataclass defaults, then each named preset in order, then
``key=value`` overrides; unknown keys are an error. An experiment (``experiments/``) names, per stage, presets of
that stage's group plus overrides (``pipeline.config.StageSpec``). The synthetic world composes three layers
per format (``sim.config.load_sim_config``): the format's own file (``sim/<format>.yaml``), the LiDAR model
(``sim/lidar/<model>.yaml``) and the format's section of a size preset (``sim/tiny.yaml``, ``sim/demo.yaml``).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from typing import Any

from pc2d.config import CONFIG_DIR, load_config

# group -> (module, schema) of the presets in configs/<group>/
SCHEMAS = {
    "experiments": ("pc2d.pipeline.config", "ExperimentConfig"),
    "scenes": ("pc2d.scenes.config", "PrepareConfig"),
    "pc2d": ("pc2d.pc2d_datasets.config", "PC2DConfig"),
    "models2d": ("pc2d.models2d.config", "Train2DConfig"),
    "fusion": ("pc2d.fusion.config", "FusionConfig"),
    "models3d": ("pc2d.models3d.config", "Train3DConfig"),
    "rare": ("pc2d.rare.config", "RareConfig"),
}
SIM_GROUPS = ("sim", "sim/lidar")  # composed per format by sim.config.load_sim_config


def names(group: str) -> list[str]:
    """The preset names of ``group`` (``sim``: the size presets and the format files)."""
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


def groups() -> list[str]:
    """Every preset group that ships: the stage groups and the synthetic world's."""
    return [*SCHEMAS, *SIM_GROUPS]


def load_preset(group: str, name: str) -> list[Any]:
    """The configs that preset ``name`` of ``group`` gives: one for a stage group, one per format it holds for
    the synthetic world (a size preset's sections, a format's own file, a LiDAR model under each format)."""
    from pc2d.sim.config import SIM_FORMATS, load_sim_config

    if group in SCHEMAS:
        module, schema = SCHEMAS[group]
        return [load_config(getattr(importlib.import_module(module), schema), [name], group=group)]
    if group == "sim/lidar":
        return [load_sim_config(fmt, None, lidar=name) for fmt in SIM_FORMATS]
    if name in SIM_FORMATS:
        return [load_sim_config(name, None)]
    from pc2d.config import load_yaml, preset_path

    return [load_sim_config(fmt, name) for fmt in load_yaml(preset_path(name, "sim")) if fmt in SIM_FORMATS]


def every_preset() -> Iterator[tuple[str, str]]:
    """(group, name) of every preset that ships."""
    for group in groups():
        for name in names(group):
            yield group, name
