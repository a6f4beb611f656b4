"""``pc2d pseudo-label`` over many scenes: resume, progress, and scale-out with ``torchrun``.

Under ``torchrun`` (``RANK`` / ``WORLD_SIZE`` set) rank r takes scenes r, r + W, r + 2W, ... of the sorted
scene list and writes them itself; views are seeded by (seed, scene name), so every file is identical to a
single-process run. A scene whose ``meta.json`` exists is skipped (resume); an interrupted one is redone.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import torch

from pc2d import __version__
from pc2d.config import to_dict
from pc2d.errors import ConfigError, DataError
from pc2d.fusion import outputs
from pc2d.fusion.config import FusionConfig
from pc2d.fusion.prior import load_prior_model, scene_prior
from pc2d.fusion.pseudo_label import pseudo_label_scene, with_trained_views
from pc2d.rerun import file_digest
from pc2d.runtime import barrier, dist_env, resolve_device
from pc2d.scenes.scene import scene_folders


def find_scenes(root: str | Path) -> list[Path]:
    """Prepared scene folders under ``root`` (or ``root`` itself if it is one), sorted by name."""
    root = Path(root)
    if (root / "meta.json").exists():
        return [root]
    scenes = scene_folders(root)
    if not scenes:
        raise DataError(root, "no prepared scenes here (expected folders with meta.json, see `pc2d prepare`)")
    return scenes


def shard(items: list, rank: int, world: int) -> list:
    """The items rank ``rank`` of ``world`` processes: ``items[rank::world]``."""
    return list(items[rank::world])


RECORD = "pseudo_label.json"


def ensemble_digest(ensemble: Any) -> str:
    """sha256 of every member's modality, weights and parameters: the ensemble's identity, whatever its files."""
    import hashlib

    h = hashlib.sha256(ensemble.taxonomy.encode())
    for m in ensemble.members:
        h.update(repr((m.modality, float(m.weight), getattr(m, "class_weights", None))).encode())
        model = getattr(m, "model", None)
        if model is None:  # a member with its own predictor (the oracle): its plain settings are its identity
            h.update(repr(sorted((k, v) for k, v in vars(m).items() if isinstance(v, (bool, int, float, str))))
                     .encode())
            continue
        for name, t in model.state_dict().items():
            h.update(name.encode())
            h.update(t.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()


def fingerprint(scene_dirs: list[Path], ensemble: Any, cfg: FusionConfig) -> dict[str, Any]:
    """What makes a pseudo-label: the fusion settings, the ensemble (and the 3D prior's checkpoint) and the
    folders of the prepared scenes."""
    fp = {"config": to_dict(cfg), "ensemble_sha256": ensemble_digest(ensemble),
          "scene_folders": sorted({str(Path(p).resolve().parent) for p in scene_dirs})}
    if cfg.prior_weight > 0:
        fp["prior_sha256"] = file_digest(cfg.prior_checkpoint)
    return fp


def check_prior(cfg: FusionConfig) -> None:
    """A 3D prior needs its checkpoint, refused before anything is written."""
    if cfg.prior_weight > 0 and not (cfg.prior_checkpoint and Path(cfg.prior_checkpoint).is_file()):
        raise ConfigError(f"fusion.prior_weight={cfg.prior_weight} needs fusion.prior_checkpoint, a 3D checkpoint "
                          f"file (got {cfg.prior_checkpoint!r}); `pc2d run` gives it the source-only model")


def claim_output(out: Path, fp: dict[str, Any], force: bool) -> None:
    """Refuse pseudo-labels of other settings, ensemble or scenes in ``out`` (``force``: remove them).

    Under torchrun rank 0 alone checks, removes and records, and the other ranks wait for it (a refusal ends
    rank 0, and torchrun then stops the others).
    """
    from pc2d.io import write_json
    from pc2d.rerun import check_fingerprint

    if dist_env().main:
        previous = [out / n for n in ("scenes", "lidarseg", *outputs.SIDE_ARRAYS, RECORD)]
        previous += [p for n in ("predictions", *outputs.SIDE_ARRAYS) for p in out.glob(f"sequences/*/{n}")]
        check_fingerprint(out / RECORD, fp, force, previous, "pseudo-labels")
        write_json(out / RECORD, {"fingerprint": fp, "version": __version__})
    barrier()


def voting_members(ensemble: Any, cfg: FusionConfig) -> Any:
    """The ensemble with only the members of ``cfg.modalities`` (all of them when it is empty)."""
    if not cfg.modalities:
        return ensemble
    have = [m.modality for m in ensemble.members]
    missing = sorted(set(cfg.modalities) - set(have))
    if missing:
        raise ConfigError(f"fusion.modalities: {missing} not in the 2D ensemble (its members: {have})")
    chosen = copy.copy(ensemble)
    chosen.members = [m for m in ensemble.members if m.modality in cfg.modalities]
    rows = [getattr(m, "class_weights", None) for m in chosen.members]
    if len(chosen.members) < len(ensemble.members) and all(r is not None for r in rows):
        chosen.members = voters_class_weights(chosen.members, rows)
    return chosen


def voters_class_weights(voters: list[Any], rows: list[list[float]]) -> list[Any]:
    """Copies of the voting members whose class weights again sum to their number in each class.

    Member class weights share each class among all trained members; among fewer voters, a class that the
    left-out members recognised would lose weight against the others (a class prior nobody chose). They are
    proportional to the members' validation IoUs, so ``class_weights_from_val`` over them is the same as over the
    voters' IoUs: the weights the ensemble would have had with the voters alone.
    """
    from pc2d.models2d.ensemble import class_weights_from_val

    out = []
    for member, weights in zip(voters, class_weights_from_val(rows)):
        member = copy.copy(member)
        member.class_weights = weights
        out.append(member)
    return out


def pseudo_label_scenes(scene_dirs: list[Path], ensemble: Any, cfg: FusionConfig, out: str | Path,
                        device: str = "cpu", progress: bool = True, force: bool = False) -> list[str]:
    """Pseudo-label this rank's share of ``scene_dirs`` into ``out``; returns the names of scenes it labelled.

    A folder of pseudo-labels made with other settings, ensemble or scenes is refused (``force``: replaced).
    """
    from pc2d.rerun import output_lock

    ensemble = voting_members(ensemble, cfg)
    with_trained_views(cfg, ensemble)  # views the ensemble was not trained on: refused before anything is written
    check_prior(cfg)
    out = Path(out)
    with output_lock(out):
        claim_output(out, fingerprint(scene_dirs, ensemble, cfg), force)
        return _pseudo_label_scenes(scene_dirs, ensemble, cfg, out, device, progress)


def _pseudo_label_scenes(scene_dirs: list[Path], ensemble: Any, cfg: FusionConfig, out: Path, device: str,
                         progress: bool) -> list[str]:
    from tqdm import tqdm

    from pc2d.scenes.scene import Scene

    info = dist_env()
    rank, world = info.rank, info.world
    dev = resolve_device(device)
    taxonomy = cfg.taxonomy or ensemble.taxonomy
    mine = shard(sorted(scene_dirs, key=lambda p: Path(p).name), rank, world)
    prior_model = load_prior_model(cfg.prior_checkpoint, taxonomy, dev) if cfg.prior_weight > 0 else None
    done = []
    show = progress and rank == 0
    for path in tqdm(mine, desc=f"pseudo-label (rank {rank}/{world})", unit="scene", disable=not show):
        scene = Scene.load(path)
        if outputs.is_finished(out, scene.name):
            continue
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        prior = None if prior_model is None else scene_prior(scene, *prior_model)
        timings["prior"] = time.perf_counter() - t0
        result = pseudo_label_scene(scene, ensemble, cfg, dev, outputs.scene_dir(out, scene.name), show, timings,
                                    prior)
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
