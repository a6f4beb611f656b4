"""``pc2d pseudo-label`` over many scenes: resume, progress, and scale-out with ``torchrun``.

Under ``torchrun`` (``RANK`` / ``WORLD_SIZE`` set) rank r takes scenes r, r + W, r + 2W, ... of the sorted
scene list and writes them itself; views are seeded by (seed, scene name), so every file is identical to a
single-process run. A scene whose ``meta.json`` exists is skipped (resume); an interrupted one is redone.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

from pc2d import __version__
from pc2d.config import to_dict
from pc2d.errors import DataError
from pc2d.fusion import outputs
from pc2d.fusion.config import FusionConfig
from pc2d.fusion.pseudo_label import pseudo_label_scene


def find_scenes(root: str | Path) -> list[Path]:
    """Prepared scene folders under ``root`` (or ``root`` itself if it is one), sorted by name."""
    root = Path(root)
    if (root / "meta.json").exists():
        return [root]
    scenes = sorted(p for p in root.iterdir() if (p / "meta.json").exists()) if root.is_dir() else []
    if not scenes:
        raise DataError(root, "no prepared scenes here (expected folders with meta.json, see `pc2d prepare`)")
    return scenes


def dist_env() -> tuple[int, int]:
    """(rank, world size) from the ``torchrun`` environment; (0, 1) outside it."""
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))


def shard(items: list, rank: int, world: int) -> list:
    """The items rank ``rank`` of ``world`` processes: ``items[rank::world]``."""
    return list(items[rank::world])


def rank_device(device: str) -> torch.device:
    """``cuda`` under torchrun means this process's GPU (``LOCAL_RANK``)."""
    d = torch.device(device)
    if d.type == "cuda" and d.index is None:
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
    return d


@contextmanager
def process_group(device: str):
    """Join the torchrun process group (gloo on CPU, nccl on CUDA) for the final barrier; no-op alone."""
    import torch.distributed as dist

    rank, world = dist_env()
    joined = world > 1 and dist.is_available() and not dist.is_initialized()
    if joined:
        dist.init_process_group("nccl" if torch.device(device).type == "cuda" else "gloo")
    try:
        yield
        if joined:
            dist.barrier()
    finally:
        if joined:
            dist.destroy_process_group()


def pseudo_label_scenes(scene_dirs: list[Path], ensemble: Any, cfg: FusionConfig, out: str | Path,
                        device: str = "cpu", progress: bool = True) -> list[str]:
    """Pseudo-label this rank's share of ``scene_dirs`` into ``out``; returns the names of scenes it labelled."""
    from tqdm import tqdm

    from pc2d.scenes.scene import Scene

    out = Path(out)
    rank, world = dist_env()
    dev = rank_device(device)
    taxonomy = cfg.taxonomy or ensemble.taxonomy
    mine = shard(sorted(scene_dirs, key=lambda p: Path(p).name), rank, world)
    done = []
    show = progress and rank == 0
    for path in tqdm(mine, desc=f"pseudo-label (rank {rank}/{world})", unit="scene", disable=not show):
        scene = Scene.load(path)
        if outputs.is_finished(out, scene.name):
            continue
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        result = pseudo_label_scene(scene, ensemble, cfg, dev, outputs.scene_dir(out, scene.name), show, timings)
        outputs.write_scene_arrays(out, scene.name, result)
        files = outputs.write_native(out, scene, result, taxonomy, cfg)
        timings["total"] = time.perf_counter() - t0
        outputs.write_timings(out, scene.name, timings)
        outputs.write_meta(out, scene.name, scene_meta(scene, result, cfg, taxonomy, ensemble, len(files)))
        done.append(scene.name)
    return done


def scene_meta(scene: Any, result: Any, cfg: FusionConfig, taxonomy: str, ensemble: Any,
               num_files: int) -> dict[str, Any]:
    """The scene's meta.json: what was labelled, how, and how much of it was seen (no timings: the file is
    identical across runs, resumes and ranks)."""
    seen = result.seen > 0
    return {
        "scene": scene.name,
        "scene_root": str(scene.root),
        "dataset": scene.dataset,
        "taxonomy": taxonomy,
        "num_points": int(len(result.label)),
        "num_classes": int(result.scores.shape[1]),
        "num_views": int(sum(int(v) for v in cfg.counts.values())),
        "members": [{"modality": m.modality, "weight": float(m.weight)} for m in ensemble.members],
        "seen_fraction": float(seen.mean()) if len(seen) else 0.0,
        "scan_files": num_files,
        "config": to_dict(cfg),
        "version": __version__,
    }
