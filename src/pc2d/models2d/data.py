"""Training and validation views for one modality: the on-the-fly PC2D dataset of prepared scenes, or an export.

Validation uses held-out views (the PC2D ``val`` split: other camera poses, drawn with another seed), scored on
a fixed subset of ``data.val_views`` of them so that every validation is comparable.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch.utils.data import Dataset, Subset

from pc2d.errors import DataError
from pc2d.models2d.config import Train2DConfig


def scene_dirs(root: str | Path) -> list[Path]:
    """Prepared scene folders under ``root`` (folders with a ``meta.json``), or ``root`` itself if it is one."""
    root = Path(root)
    if (root / "meta.json").is_file():
        return [root]
    dirs = sorted(p.parent for p in root.glob("*/meta.json"))
    if not dirs:
        raise DataError(root, "no prepared scenes here (folders with a meta.json); run `pc2d prepare` first")
    return dirs


def check_export(root: Path, info: dict, modality: str, taxonomy: str) -> None:
    """An exported dataset must hold views of the modality and labels in the taxonomy being trained."""
    from pc2d.taxonomy import get_system

    wanted = {"modality": modality, "taxonomy": get_system(taxonomy).name}
    wrong = {k: info[k] for k, v in wanted.items() if k in info and info[k] != v}
    if wrong:
        raise DataError(root / "info.json", f"exported PC2D dataset has {wrong}, training needs {wanted}")


def trained_views(dataset: Dataset) -> dict[str, dict[str, Any]] | None:
    """The view settings (``pc2d_datasets.config.view_settings``) of a PC2D training set, on-the-fly or exported;
    None for any other dataset."""
    from pc2d.config import to_dict
    from pc2d.pc2d_datasets import ExportedPC2D, PC2DDataset
    from pc2d.pc2d_datasets.config import view_settings

    if isinstance(dataset, PC2DDataset):
        return view_settings(to_dict(dataset.cfg))
    if isinstance(dataset, ExportedPC2D) and "config" in dataset.info:
        return view_settings(dataset.info["config"])
    return None


def configured_views(train_config: dict[str, Any]) -> dict[str, dict[str, Any]] | None:
    """The view settings a run's config names (its PC2D preset and overrides), for checkpoints written before
    they recorded ``trained_views``; None for a run on an exported dataset or without a config."""
    from pc2d.config import load_config, to_dict
    from pc2d.pc2d_datasets import PC2DConfig
    from pc2d.pc2d_datasets.config import view_settings

    data = (train_config or {}).get("data")
    if not data or data.get("exported"):
        return None
    return view_settings(to_dict(load_config(PC2DConfig, [data["pc2d_preset"]], data["pc2d_overrides"],
                                             group="pc2d")))


def build_datasets(cfg: Train2DConfig, modality: str, scenes: str | Path | None) -> tuple[Dataset, Dataset]:
    """(train, val) views of ``modality``; ``cfg.data.exported`` wins over ``scenes`` when set."""
    if cfg.data.exported:
        from pc2d.pc2d_datasets import ExportedPC2D

        root = Path(cfg.data.exported.format(modality=modality))
        train, val = ExportedPC2D(root, "train"), ExportedPC2D(root, "val")
        check_export(root, train.info, modality, cfg.taxonomy)
    else:
        if scenes is None:
            raise DataError(None, "train-2d needs --scenes DIR (prepared scenes) or data.exported=DIR")
        from pc2d.config import load_config
        from pc2d.pc2d_datasets import PC2DConfig, PC2DDataset

        pc2d_cfg = load_config(PC2DConfig, [cfg.data.pc2d_preset], cfg.data.pc2d_overrides, group="pc2d")
        dirs = scene_dirs(scenes)
        train = PC2DDataset(dirs, modality, cfg.taxonomy, pc2d_cfg, split="train", seed=cfg.seed)
        val = PC2DDataset(dirs, modality, cfg.taxonomy, pc2d_cfg, split="val", seed=cfg.seed + 1)
    if len(train) == 0:
        raise DataError(scenes, f"no training views for modality {modality!r}")
    n_val = len(val) if cfg.data.val_views <= 0 else min(cfg.data.val_views, len(val))
    return train, Subset(val, range(n_val))
