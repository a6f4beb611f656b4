"""What ``pc2d pseudo-label`` writes, and how a finished scene is recognised (resume).

Layout under ``--out``::

    scenes/<scene>/
      scores.npy       (N, C) float32  summed ensemble scores per scene point
      votes.npy        (N, C) int32    hard votes (one per view and member that saw the point)
      label.npy        (N,)   int64    pseudo-label, internal id of the taxonomy (0 = ignore / unseen)
      seen.npy         (N,)   int32    number of views that saw the point
      confidence.npy   (N,)   float32  by fusion.confidence: the winner's share of the scores, or its lead over
                                       class 0 (0 = unseen)
      mesh_*.npy, mesh.json            occlusion mesh cache (occlusion=mesh)
      timings.json                     seconds per phase (render, model, occlusion, backproject, ...)
      meta.json                        written last: its presence marks the scene finished
    sequences/<seq>/predictions/NNNNNN.label        SemanticKITTI / SynLiDAR: uint32 raw ids
    sequences/<seq>/pseudo_internal/NNNNNN.npy      int16 internal ids of every original scan point
    sequences/<seq>/pseudo_confidence/NNNNNN.npy    float32 confidences
    sequences/<seq>/pseudo_distribution/NNNNNN.npy  (N, C) float16 fused class distributions (only with
                                                    ``write_distributions``; rows of unseen points zero)
    lidarseg/<split>/<token>_lidarseg.bin           nuScenes: uint8 raw lidarseg ids (key frames by default)
    pseudo_internal/<token>.npy, pseudo_confidence/<token>.npy   nuScenes internal ids and confidences
    pseudo_distribution/<token>.npy                                nuScenes distributions (``write_distributions``)

Raw ids go through ``LabelMap.inverse`` of the taxonomy; points cropped away during scene preparation and
points no view saw get the raw "unlabelled" id 0 (internal 0, confidence 0; unless ``fill_unseen_k`` fills them). Extension scans of a scene
(``meta["extension"]``) belong to a neighbouring scene and are not written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pc2d.fusion.voting import FusionResult
from pc2d.io import write_json, write_npy

ARRAYS = ("scores", "votes", "label", "seen", "confidence")
SIDE_ARRAYS = ("pseudo_internal", "pseudo_confidence", "pseudo_distribution")  # per scan, beside its labels


def scene_dir(out: Path, scene_name: str) -> Path:
    """Output folder of one scene."""
    return Path(out) / "scenes" / scene_name


def is_finished(out: Path, scene_name: str) -> bool:
    """A scene whose outputs are all written (meta.json comes last)."""
    return (scene_dir(out, scene_name) / "meta.json").exists()


def load_result(out: Path, scene_name: str) -> FusionResult:
    """Read a finished scene's arrays back (memory-mapped)."""
    d = scene_dir(out, scene_name)
    return FusionResult(**{n: np.load(d / f"{n}.npy", mmap_mode="r") for n in ARRAYS})


def write_scene_arrays(out: Path, scene_name: str, result: FusionResult) -> None:
    """The per-scene accumulators and labels, each file atomically."""
    d = scene_dir(out, scene_name)
    for name in ARRAYS:
        write_npy(d / f"{name}.npy", getattr(result, name))


def write_timings(out: Path, scene_name: str, timings: dict[str, float]) -> None:
    """Seconds per phase, apart from meta.json so that meta.json is identical across runs."""
    write_json(scene_dir(out, scene_name) / "timings.json", {k: round(v, 4) for k, v in timings.items()})


def write_meta(out: Path, scene_name: str, meta: dict[str, Any]) -> None:
    """The completion marker and record of how the scene was labelled."""
    write_json(scene_dir(out, scene_name) / "meta.json", meta)


def written_scans(scene: Any, cfg: Any) -> list[int]:
    """Indices of the scene's scans that get native pseudo-label files: not the extension scans of a neighbouring
    scene, and only key frames (``meta["key_frame"]``, nuScenes) unless ``nuscenes_all_sweeps``."""
    n = len(scene.scans)
    ext = scene.meta.get("extension") or [False] * n
    key = scene.meta.get("key_frame") or [True] * n
    return [i for i in range(n) if not ext[i] and (cfg.nuscenes_all_sweeps or key[i])]


def write_native(out: Path, scene: Any, result: FusionResult, taxonomy: str, cfg: Any) -> list[Path]:
    """Per original scan: raw-id pseudo-labels in the dataset's format plus internal ids and confidences (and the
    fused distributions with ``cfg.write_distributions``)."""
    from pc2d.formats import Scan, get_format
    from pc2d.taxonomy import get_mapping

    fmt = get_format(scene.dataset)
    inverse = get_mapping(scene.dataset, taxonomy).inverse
    out = Path(out)
    paths = []
    for i in written_scans(scene, cfg):
        internal = scene.scan_values(result.label, i, fill=0)
        confidence = scene.scan_values(result.confidence, i, fill=0.0)
        scan = Scan(str(scene.meta["sequence"]), scene.scans[i])
        paths.append(fmt.write_prediction(out, scan, inverse[internal], split=cfg.nuscenes_split))
        write_npy(fmt.side_array_path(out, scan, "pseudo_internal"), internal.astype(np.int16))
        write_npy(fmt.side_array_path(out, scan, "pseudo_confidence"), confidence.astype(np.float32))
        if cfg.write_distributions:
            distribution = scene.scan_values(result.distribution, i, fill=0.0)
            write_npy(fmt.side_array_path(out, scan, "pseudo_distribution"), distribution.astype(np.float16))
    return paths
