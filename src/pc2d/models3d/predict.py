"""Inference: one scan -> one label per original point; a dataset -> native prediction files.

Class 0 (ignore/background) is never predicted: under the SemanticKITTI/mmdet3d rule that the paper follows,
predicting "ignore" on a labelled point counts as an error, and the loss never trains class 0 anyway.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from pc2d.io import write_json
from pc2d.models3d.config import DataConfig
from pc2d.models3d.voxelize import collate, make_sample, normalise_intensity


def _data_cfg(cfg: Any) -> DataConfig:
    return cfg.data if hasattr(cfg, "data") else cfg


def batch_tensors(batch: dict[str, Any], device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """(feats, coords) of a collated batch on ``device``."""
    feats = torch.from_numpy(batch["feats"]).to(device)
    coords = torch.from_numpy(np.ascontiguousarray(batch["coords"])).to(device)
    return feats, coords


# Scans per forward pass when predicting a dataset: spconv's per-layer costs are shared, faster on a CPU
# (benchmarks/models3d.py: batched_speedup); eval-mode BatchNorm keeps every scan's result its own.
PREDICT_BATCH = 4


@torch.no_grad()
def scans_probs(model: torch.nn.Module, scans: list[np.ndarray], cfg: Any) -> list[torch.Tensor]:
    """Per scan (N, 4), the (N, K-1) softmax over classes 1..K-1 of every original point, on the model's
    device; the scans go through the network as one batch (empty scans give (0, K-1))."""
    d = _data_cfg(cfg)
    device = next(model.parameters()).device
    num_classes = int(getattr(model, "num_classes"))
    full = [i for i, p in enumerate(scans) if len(p)]
    out = [torch.zeros((0, num_classes - 1), device=device) for _ in scans]
    if not full:
        return out
    samples = [make_sample(scans[i][:, :3], normalise_intensity(scans[i][:, 3], d.intensity), None,
                           d.voxel_size, d.features, num_classes) for i in full]
    batch = collate(samples)
    feats, coords = batch_tensors(batch, device)
    was_training = model.training
    model.eval()
    logits = model(feats, coords, len(samples))
    model.train(was_training)
    probs = torch.softmax(logits[:, 1:].float(), dim=1)
    starts = [0, *batch["offset"][:-1]]
    for i, start, sample in zip(full, starts, samples):
        out[i] = probs[int(start) + torch.from_numpy(sample["inverse"]).to(device)]
    return out


def predict_scan(model: torch.nn.Module, points: np.ndarray, cfg: Any) -> np.ndarray:
    """(N,) int64 internal ids (1..K-1), one per original point, in the scan's order."""
    return scans_confidence(model, [points], cfg)[0][1]


def scans_confidence(model: torch.nn.Module, scans: list[np.ndarray], cfg: Any
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per scan, (confidence (N,) float32 = max softmax, internal ids (N,) int64) of every original point."""
    out = []
    for probs in scans_probs(model, scans, cfg):
        conf, idx = probs.max(1)
        out.append((conf.cpu().numpy().astype(np.float32), idx.cpu().numpy().astype(np.int64) + 1))
    return out


def chunks(items: list[int], size: int = PREDICT_BATCH) -> list[list[int]]:
    """``items`` in consecutive groups of ``size`` (the last one shorter)."""
    return [items[k:k + size] for k in range(0, len(items), size)]


RECORD = "predict.json"


def predict_dataset(checkpoint: str | Path, data: DataConfig, out: str | Path, device: str = "auto",
                    overwrite: bool = False, progress: bool = True, threads: int | None = None,
                    force: bool = False) -> int:
    """Write native predictions of every selected scan under ``out``; skips scans already written.

    ``data`` names the dataset/root/split to predict; voxel size, features, intensity normalisation and taxonomy
    come from the checkpoint's training config, and so does the CPU thread count unless ``threads`` is given.
    A folder of predictions of another checkpoint or dataset is refused (``force``: they are removed first).
    Returns the number of scans predicted now.
    """
    from pc2d.models3d.checkpoint import load_minkunet
    from pc2d.rerun import output_lock
    from pc2d.runtime import torch_threads

    model, meta = load_minkunet(checkpoint, "cpu")
    with torch_threads(meta["cfg"].threads if threads is None else threads), output_lock(out):
        return _predict_dataset(checkpoint, model, meta, data, out, device, overwrite, progress, force)


def _predict_dataset(checkpoint: str | Path, model: torch.nn.Module, meta: dict[str, Any], data: DataConfig,
                     out: str | Path, device: str, overwrite: bool, progress: bool, force: bool) -> int:
    from pc2d.models3d.data import ScanSource
    from pc2d.runtime import resolve_device

    dev = resolve_device(device)
    model.bk.prepare(dev)
    model.to(dev)
    trained = meta["cfg"].data
    data = DataConfig(**{**vars(data), "voxel_size": trained.voxel_size, "features": trained.features,
                         "intensity": trained.intensity, "taxonomy": trained.taxonomy, "labels": "gt"})
    source = ScanSource(data, require_labels=False)
    split = data.split if data.split != "all" else "test"
    claim_output(Path(out), checkpoint, data, source, force)
    todo = [i for i in range(len(source)) if overwrite or not source.output_path(i, out, split).exists()]
    bar = tqdm(total=len(todo), desc="predict", unit="scan", disable=not progress)
    for group in chunks(todo):
        # a scan without points gets an empty prediction file, as it has no label
        for i, (_, ids) in zip(group, scans_confidence(model, [source.points(i) for i in group], data)):
            source.write_labels(i, ids, out, split)
        bar.update(len(group))
    bar.close()
    return len(todo)


def fingerprint(checkpoint: str | Path, data: DataConfig) -> dict[str, Any]:
    """What makes a prediction file: the checkpoint's content and the dataset it reads (not the selection)."""
    from pc2d.rerun import file_digest

    return {"checkpoint_sha256": file_digest(checkpoint), "dataset": data.dataset,
            "root": str(Path(data.root).resolve()), "taxonomy": data.taxonomy,
            "nuscenes_version": data.nuscenes_version}


def claim_output(out: Path, checkpoint: str | Path, data: DataConfig, source: Any, force: bool) -> None:
    """Refuse predictions of another checkpoint or dataset in ``out`` (``force``: remove them); record ours,
    with every sequence/scene the folder holds predictions of (this run's and earlier ones)."""
    from pc2d.rerun import check_fingerprint, read_record

    fp = fingerprint(checkpoint, data)
    previous = [out / "lidarseg", *(p for p in out.glob("sequences/*/predictions"))]
    check_fingerprint(out / RECORD, fp, force, [*previous, out / RECORD], "predictions")
    groups = set((read_record(out / RECORD) or {}).get("groups", [])) | {r.group for r in source.refs}
    write_json(out / RECORD, {"fingerprint": fp, "checkpoint": str(checkpoint), "dataset": data.dataset,
                              "root": data.root, "taxonomy": data.taxonomy, "groups": sorted(groups)})
