"""The ensemble file: one trained 2D model per modality, used together for pseudo-labelling.

Format (YAML; checkpoint paths relative to the file's folder)::

    taxonomy: common10
    members:
      - {modality: intensity, model: segformer-b0, checkpoint: intensity/checkpoint.pt, weight: 1.0}
      - {modality: depth,     model: segformer-b0, checkpoint: depth/checkpoint.pt,     weight: 1.0}

A member may also carry ``class_weights`` (one per class of the taxonomy): its score of class c counts
``weight * class_weights[c]`` times in the fusion (``class_weights_from_val`` derives them from validation IoUs).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml

from pc2d.errors import DataError
from pc2d.io import write_text
from pc2d.models2d.checkpoint import load_segmenter
from pc2d.models2d.data import configured_views
from pc2d.models2d.zoo import Segmenter2D

MODALITIES = ("intensity", "depth", "normals", "rgb")


@dataclass
class MemberSpec:
    """One ensemble line as written in the file (checkpoint may be missing before training)."""

    modality: str
    model: str = "segformer-b0"
    checkpoint: str | None = None
    weight: float = 1.0
    class_weights: list[float] | None = None


@dataclass
class Member:
    """A loaded ensemble member."""

    modality: str
    model: Segmenter2D
    weight: float
    class_weights: list[float] | None = None
    views: dict[str, dict[str, Any]] | None = None  # the view settings it was trained on (checkpoint meta)


def class_weights_from_val(val_ious: list[list[float | None]]) -> list[list[float]]:
    """Per member, per class: its share of that class's validation IoU summed over the members, times the number
    of members (beyond the paper). Each class's weights sum to the number of members, as with plain weights 1,
    so no class gains over another; a class goes to the members that recognise it on held-out source views
    (flat ground classes to intensity rather than to depth and normals). Classes no member recognises (or that
    validation did not see, ``None``, as class 0) keep weight 1."""
    ious = torch.tensor([[0.0 if v is None else float(v) for v in row] for row in val_ious], dtype=torch.float64)
    total = ious.sum(0)
    weights = torch.where(total > 0, len(val_ious) * ious / total.clamp_min(1e-12), torch.ones_like(ious))
    return [[round(float(w), 6) for w in row] for row in weights]


@dataclass
class Ensemble:
    """Loaded members and the target taxonomy they predict."""

    taxonomy: str
    members: list[Member]


def read_ensemble_file(path: str | Path) -> tuple[str, list[MemberSpec]]:
    """Parse and check an ensemble YAML: ``(taxonomy, member specs)``."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise DataError(path, f"cannot read ensemble file: {e}") from e
    if not isinstance(data, dict) or not isinstance(data.get("members"), list) or not data["members"]:
        raise DataError(path, "an ensemble file needs 'taxonomy' and a non-empty 'members' list")
    specs = [_member_spec(m, path) for m in data["members"]]
    return str(data.get("taxonomy", "common10")), specs


def _member_spec(entry: Any, path: Path) -> MemberSpec:
    if not isinstance(entry, dict) or "modality" not in entry:
        raise DataError(path, f"ensemble member {entry!r} needs at least a 'modality'")
    unknown = set(entry) - {"modality", "model", "checkpoint", "weight", "class_weights"}
    if unknown:
        raise DataError(path, f"ensemble member has unknown keys {sorted(unknown)}")
    if entry["modality"] not in MODALITIES:
        raise DataError(path, f"unknown modality {entry['modality']!r}; known: {', '.join(MODALITIES)}")
    return MemberSpec(**entry)


def write_ensemble_file(path: str | Path, taxonomy: str, members: list[MemberSpec]) -> None:
    """Write the ensemble YAML atomically, with checkpoint paths relative to its folder."""
    path = Path(path)
    rows = []
    for m in members:
        ckpt = None if m.checkpoint is None else os.path.relpath(Path(m.checkpoint).resolve(), path.parent.resolve())
        row = {"modality": m.modality, "model": m.model, "checkpoint": ckpt, "weight": float(m.weight)}
        if m.class_weights is not None:
            row["class_weights"] = [float(w) for w in m.class_weights]
        rows.append(row)
    write_text(path, yaml.safe_dump({"taxonomy": taxonomy, "members": rows}, sort_keys=False))


def load_ensemble(path: str | Path, device: str | torch.device = "cpu") -> Ensemble:
    """Load every member's checkpoint onto ``device`` (eval mode); checks that they agree with the taxonomy."""
    from pc2d.taxonomy import get_system

    path = Path(path)
    taxonomy, specs = read_ensemble_file(path)
    num_classes = get_system(taxonomy).num_classes
    members = []
    for spec in specs:
        if spec.checkpoint is None:
            raise DataError(path, f"member {spec.modality!r} has no checkpoint (train it with `pc2d train-2d`)")
        ckpt = path.parent / spec.checkpoint
        model, meta = load_segmenter(ckpt)
        if model.num_classes != num_classes:
            raise DataError(ckpt, f"model predicts {model.num_classes} classes, taxonomy {taxonomy!r} has {num_classes}")
        if meta.get("modality") not in (None, spec.modality):
            raise DataError(ckpt, f"trained on {meta['modality']!r} views, listed as {spec.modality!r} in {path}")
        if spec.class_weights is not None and len(spec.class_weights) != num_classes:
            raise DataError(path, f"member {spec.modality!r} has {len(spec.class_weights)} class_weights, "
                                  f"taxonomy {taxonomy!r} has {num_classes} classes")
        views = meta["views"] if "views" in meta else configured_views(meta.get("train_config", {}))
        members.append(Member(spec.modality, model.to(device), float(spec.weight), spec.class_weights, views))
    return Ensemble(taxonomy, members)
