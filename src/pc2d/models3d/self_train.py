"""Peer baseline: self-training. The source model labels the target training scans; its confident
predictions become pseudo-labels (native format, the same tree layout as ``pc2d pseudo-label``); the source model
is then fine-tuned on them exactly like the method's fine-tuning, so both are compared on equal terms.

Selection: ``threshold`` keeps points whose max softmax >= ``self_train.threshold``; ``top_p`` keeps, for each
predicted class, its ``self_train.top_p`` most confident points over the whole target training set (class-
balanced, CBST style), so rare classes are not drowned by a global threshold. Unkept points get class 0
(written as the dataset's unlabelled id) and are ignored by the loss.

Folder: ``<out>/self_train/scores/<i>.npz`` (confidence + class per point, resumable), ``<out>/self_train/labels``
(the source model's labels of every point, before selection: what the method's pseudo-labels are compared
with), ``<out>/self_train/pseudo`` (the selected pseudo-label tree), then the usual run files in ``<out>``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pc2d.errors import ConfigError
from pc2d.io import atomic_path, write_json
from pc2d.models3d.checkpoint import load_minkunet
from pc2d.models3d.config import Train3DConfig, validate
from pc2d.models3d.data import ScanSource
from pc2d.models3d.predict import confidence, predict_scans
from pc2d.models3d.selection import class_thresholds, select
from pc2d.models3d.train import train_3d
from pc2d.runtime import resolve_device, torch_threads


def _score_scans(cfg: Train3DConfig, source: ScanSource, folder: Path) -> list[Path]:
    model, _ = load_minkunet(cfg.init, resolve_device(cfg.device))
    paths = [folder / f"{i:07d}.npz" for i in range(len(source))]
    todo = [i for i, p in enumerate(paths) if not p.exists()]
    for i, probs in tqdm(predict_scans(model, ((i, source.points(i)) for i in todo), cfg), total=len(todo),
                         desc="self-train: label", unit="scan"):
        conf, ids = confidence(probs)
        with atomic_path(paths[i]) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, conf=conf, ids=ids.astype(np.uint8))
    return paths


def self_labels_dir(cfg: Train3DConfig) -> Path:
    """The tree of the source model's labels of the target training scans (every point, before selection)."""
    return Path(cfg.out) / "self_train" / "labels"


def make_self_labels(cfg: Train3DConfig) -> Path:
    """Score the target training scans with the source model and write the selected pseudo-labels."""
    source = ScanSource(replace(cfg.data, labels="gt"), require_labels=False)
    work = Path(cfg.out) / "self_train"
    paths = _score_scans(cfg, source, work / "scores")
    scores = [np.load(p) for p in paths]
    conf = np.concatenate([s["conf"] for s in scores])
    ids = np.concatenate([s["ids"] for s in scores]).astype(np.int64)
    thr = class_thresholds(conf, ids, source.num_classes, cfg.self_train)
    pseudo = work / "pseudo"
    split = cfg.data.split if cfg.data.split != "all" else "train"
    kept = 0
    for i, s in enumerate(scores):
        labels = select(s["conf"], s["ids"].astype(np.int64), thr)
        kept += int((labels > 0).sum())
        source.write_labels(i, labels, pseudo, split)
        source.write_labels(i, s["ids"].astype(np.int64), self_labels_dir(cfg), split)
    thresholds = [float(t) if np.isfinite(t) else None for t in thr]  # None: class never kept
    write_json(work / "selection.json", {"mode": cfg.self_train.mode, "thresholds": thresholds,
                                         "points": int(conf.size), "kept": kept,
                                         "kept_fraction": kept / max(conf.size, 1)})
    return pseudo


def self_train(cfg: Train3DConfig, resume: bool = False, progress: bool = True) -> Path:
    """Self-training baseline: pseudo-labels from the source model ``cfg.init``, then fine-tuning on them."""
    validate(cfg)
    if not cfg.init or not cfg.out:
        raise ConfigError("self-training needs the source model (--init) and an output folder (--out)")
    with torch_threads(cfg.threads):
        pseudo = make_self_labels(cfg)
    # already selected by self_train's rule; its labels have no fused distributions
    selected = replace(cfg.data, labels=str(pseudo), pseudo_top_p=0.0, pseudo_target="label")
    return train_3d(replace(cfg, data=selected), resume=resume, progress=progress)
