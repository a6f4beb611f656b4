"""Inference: one scan -> one label per original point; a dataset -> native prediction files.

Class 0 (ignore/background) is never predicted: under the SemanticKITTI/mmdet3d rule that the paper follows,
predicting "ignore" on a labelled point counts as an error, and the loss never trains class 0 anyway.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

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


# Scans per forward pass when predicting, and the voxels they may hold together: spconv's per-layer costs are
# shared, 1.4x faster on the demo's scans (12-22k voxels) on a CPU, while scans of 46k voxels gain nothing there
# (benchmarks/models3d.py: batched_speedup), so a batch also stops at the voxel budget. Eval-mode BatchNorm keeps
# every scan's result its own.
PREDICT_BATCH = 4
PREDICT_VOXELS = 120_000

K = TypeVar("K")


def predict_scans(model: torch.nn.Module, scans: Iterable[tuple[K, np.ndarray]], cfg: Any
                  ) -> Iterator[tuple[K, torch.Tensor]]:
    """``(key, probs)`` per ``(key, points (N, 4))``, in order: ``probs`` (N, K-1) is the softmax over classes
    1..K-1 of every original point, on the model's device ((0, K-1) for an empty scan). Scans are voxelised one
    at a time and go through the network in batches of at most ``PREDICT_BATCH`` scans and ``PREDICT_VOXELS``
    voxels."""
    d = _data_cfg(cfg)
    num_classes = int(getattr(model, "num_classes"))
    pending: list[tuple[K, dict[str, np.ndarray] | None]] = []
    for key, points in scans:
        sample = make_sample(points[:, :3], normalise_intensity(points[:, 3], d.intensity), None, d.voxel_size,
                             d.features, num_classes) if len(points) else None
        voxels = sum(len(s["coords"]) for _, s in pending if s is not None)
        if pending and (len(pending) == PREDICT_BATCH
                        or sample is not None and voxels + len(sample["coords"]) > PREDICT_VOXELS):
            yield from zip((k for k, _ in pending), _batch_probs(model, [s for _, s in pending]))
            pending = []
        pending.append((key, sample))
    if pending:
        yield from zip((k for k, _ in pending), _batch_probs(model, [s for _, s in pending]))


@torch.no_grad()
def _batch_probs(model: torch.nn.Module, samples: list[dict[str, np.ndarray] | None]) -> list[torch.Tensor]:
    """One forward pass over the voxel ``samples`` of a batch (None: an empty scan); per-point softmax of each."""
    device = next(model.parameters()).device
    out = [torch.zeros((0, int(getattr(model, "num_classes")) - 1), device=device) for _ in samples]
    full = [i for i, s in enumerate(samples) if s is not None]
    if not full:
        return out
    batch = collate([samples[i] for i in full])
    feats, coords = batch_tensors(batch, device)
    was_training = model.training
    model.eval()
    logits = model(feats, coords, len(full))
    model.train(was_training)
    probs = torch.softmax(logits[:, 1:].float(), dim=1)
    for i, start in zip(full, [0, *batch["offset"][:-1]]):
        out[i] = probs[int(start) + torch.from_numpy(samples[i]["inverse"]).to(device)]
    return out


def confidence(probs: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """(confidence (N,) float32 = max softmax, internal ids (N,) int64) of a scan's ``predict_scans`` result."""
    conf, idx = probs.max(1)
    return conf.cpu().numpy().astype(np.float32), idx.cpu().numpy().astype(np.int64) + 1


def predict_scan(model: torch.nn.Module, points: np.ndarray, cfg: Any) -> np.ndarray:
    """(N,) int64 internal ids (1..K-1), one per original point, in the scan's order."""
    return confidence(next(predict_scans(model, [(0, points)], cfg))[1])[1]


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
    # a scan without points gets an empty prediction file, as it has no label
    for i, probs in tqdm(predict_scans(model, ((i, source.points(i)) for i in todo), data), total=len(todo),
                         desc="predict", unit="scan", disable=not progress):
        source.write_labels(i, confidence(probs)[1], out, split)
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
