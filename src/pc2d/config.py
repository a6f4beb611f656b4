"""Typed configs: dataclasses as schemas, YAML presets under ``src/pc2d/configs/``, ``key=value`` overrides.

Every stage owns one dataclass (e.g. ``pc2d.sim.config.SimConfig``). ``load_config`` merges, in order, the
dataclass defaults, any YAML presets (a path or a preset name such as ``demo``) and command-line overrides
(``render.width=512``), and returns a validated instance of the dataclass. Unknown keys are an error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pc2d.errors import ConfigError

T = TypeVar("T")

CONFIG_DIR = Path(__file__).resolve().parent / "configs"  # the presets ship inside the package


def preset_path(name_or_path: str | Path, group: str | None = None) -> Path:
    """Resolve a preset: an existing file path, or ``configs/[<group>/]<name>.yaml``."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    candidates = [CONFIG_DIR / group / f"{p}.yaml"] if group else []
    candidates.append(CONFIG_DIR / f"{p}.yaml")
    for c in candidates:
        if c.exists():
            return c
    known = sorted(q.stem for q in (CONFIG_DIR / group if group else CONFIG_DIR).glob("*.yaml"))
    raise ConfigError(f"unknown preset {name_or_path!r}; known presets: {', '.join(known) or 'none'}")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML file into a plain dict (empty file -> {})."""
    import yaml

    try:
        data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    except (OSError, OmegaConfBaseException, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: cannot read config: {' '.join(str(e).split())}") from e
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{path}: a config file must hold a mapping of keys, not a {type(data).__name__}")
    return data or {}


def load_config(
    schema: type[T],
    presets: Iterable[str | Path | Mapping[str, Any]] = (),
    overrides: Iterable[str] = (),
    group: str | None = None,
    section: str | None = None,
) -> T:
    """Build a ``schema`` instance from defaults, presets (paths, names or dicts) and ``key=value`` overrides.

    ``section`` picks one top-level key of each YAML preset (an experiment file holds one section per stage).
    """
    cfg = OmegaConf.structured(schema)
    try:
        for p in presets:
            data = dict(p) if isinstance(p, Mapping) else load_yaml(preset_path(p, group))
            if section is not None:
                data = data.get(section, {}) or {}
            cfg = OmegaConf.merge(cfg, data)
        ov = list(overrides)
        if ov:
            cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(ov))
        result = OmegaConf.to_object(cfg)
    except OmegaConfBaseException as e:
        raise ConfigError(f"config for {schema.__name__}: {e.msg if hasattr(e, 'msg') else e}") from e
    check_ranges(result)
    return result  # type: ignore[return-value]


# Keys whose values no library accepts outside a range, whatever the stage: (test on the key, bound, text).
RANGE_RULES: tuple[tuple[Any, float, bool, str], ...] = (
    (lambda k: k == "lr", 0.0, True, "> 0"),
    (lambda k: k == "min_lr" or k.endswith("_lr_mult") or k == "weight_decay", 0.0, False, ">= 0"),
    (lambda k: k in ("width", "height"), 0.0, True, "> 0"),
    (lambda k: k == "epochs" or k.endswith("iterations"), 0.0, False, ">= 0"),
    (lambda k: k == "batch_size", 1.0, False, ">= 1"),
)


def check_ranges(cfg: Any, prefix: str = "") -> None:
    """Refuse, by its dotted key, a value that would reach a library as a crash or a silent no-op
    (``lr=-1``, ``views.width=0``, ``iterations=-5``); nested dataclasses are checked too."""
    if not dataclasses.is_dataclass(cfg):
        return
    for f in dataclasses.fields(cfg):
        value, key = getattr(cfg, f.name), f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            check_ranges(value, f"{key}.")
            continue
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        for applies, bound, strict, text in RANGE_RULES:
            if applies(f.name) and not (value > bound if strict else value >= bound):
                raise ConfigError(f"{key}={value} must be {text}")


def to_dict(cfg: Any) -> dict[str, Any]:
    """A dataclass config as a plain dict (for meta.json, manifests and checkpoints)."""
    return dataclasses.asdict(cfg)


def check_section(schema: type, values: Mapping[str, Any], key: str) -> None:
    """A plain-dict section (overrides of another stage's config, e.g. ``fusion.placement``) is checked by that
    config: unknown keys and out-of-range values are refused, by their dotted key, before any work starts."""
    fields = {f.name for f in dataclasses.fields(schema)}
    unknown = sorted(set(values) - fields)
    if unknown:
        raise ConfigError(f"{key}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}")
    check_ranges(schema(**values), f"{key}.")
