"""Pseudo-labels of one scene: render every inference view, run the ensemble, back-project, vote.

Per batch of views: one z-buffer render per view (shared by every member: the geometry is the same, only the
modality colours differ), one model forward per member, then per view the depth crop + occlusion test and the
accumulation of the weighted ensemble scores and of each member's hard vote. Rendering and back-projection
only read the runs of spatial cells that intersect the view's frustum (``pc2d.render.cull``), in place.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from pc2d.errors import ConfigError
from pc2d.fusion.backproject import fill_depth_holes, in_view, occlusion_test
from pc2d.fusion.config import FusionConfig
from pc2d.fusion.predictors import member_predictor
from pc2d.fusion.voting import Accumulator, FusionResult, finalize
from pc2d.render.cull import CellIndex, render_culled, view_ranges
from pc2d.render.zbuffer import to_tensor
from pc2d.runtime import autocast, autocast_dtype

DepthSource = Callable[[Any, Any, Tensor, Tensor], "Tensor | None"]

# Inference views go up to 15 m of extra altitude (top/bottom), 10 m in training (views/placement.py).
INFERENCE_PLACEMENT = {"top_altitude": 15.0, "bottom_altitude": 15.0}


class Timer:
    """Wall-clock and process CPU seconds per phase (CUDA synchronised so GPU work is charged to its phase).

    CPU seconds (all threads) are kept beside wall seconds because on a shared machine wall time measures the
    neighbours as much as the work.
    """

    PHASES = ("setup", "render", "model", "occlusion", "backproject")

    def __init__(self, device: torch.device):
        self.cuda = device.type == "cuda"
        self.seconds: dict[str, float] = {p: 0.0 for p in self.PHASES} | {f"{p}_cpu": 0.0 for p in self.PHASES}

    @contextmanager
    def phase(self, name: str):
        if self.cuda:
            torch.cuda.synchronize()
        t0, c0 = time.perf_counter(), time.process_time()
        yield
        if self.cuda:
            torch.cuda.synchronize()
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
        self.seconds[f"{name}_cpu"] = self.seconds.get(f"{name}_cpu", 0.0) + time.process_time() - c0


def inference_views(scene: Any, cfg: FusionConfig) -> list:
    """The scene's inference cameras, as (family, Camera), deterministic in (cfg.seed, scene name)."""
    from pc2d.views.placement import PlacementConfig, sample_views, scene_placement

    placement = PlacementConfig(**{**INFERENCE_PLACEMENT, **scene_placement(scene.meta), **cfg.placement})
    counts = {k: int(v) for k, v in cfg.counts.items()}
    return sample_views(np.asarray(scene.poses), counts, placement, seed=cfg.seed, scene=scene.name)


def with_trained_views(cfg: FusionConfig, ensemble: Any) -> FusionConfig:
    """``cfg`` with the view size and point drawing its 2D members were trained on (``Member.views``, from their
    checkpoints), so that the fusion shows each model the views it learnt from; ``cfg`` itself for members that
    record none (an oracle, a camera-image model). Members trained on different views, or a ``placement`` /
    ``render`` setting of ``cfg`` that asks for other values, are a ConfigError."""
    trained = [m.views for m in ensemble.members if getattr(m, "views", None)]
    if not trained:
        return cfg
    if any(t != trained[0] for t in trained):
        raise ConfigError(f"the 2D ensemble's members were trained on different views ({trained}); the fusion "
                          "shows every member the same views: train them on the same PC2D settings")
    for section, values in trained[0].items():
        asked = getattr(cfg, section)
        wrong = {k: asked[k] for k, v in values.items() if k in asked and asked[k] != v}
        if wrong:
            key, value = next(iter(wrong.items()))
            raise ConfigError(f"fusion.{section}.{key}={value!r}, but the 2D ensemble was trained on views with "
                              f"{key}={values[key]!r}: leave it out (the fusion takes the ensemble's) or train the "
                              "ensemble on such views")
    return replace(cfg, placement={**cfg.placement, **trained[0]["placement"]},
                   render={**cfg.render, **trained[0]["render"]})


def depth_source(cfg: FusionConfig, scene: Any, cache_dir: Path | None) -> DepthSource:
    """``(camera, render, pixels, depths) -> depth map (H, W) or None`` for the configured occlusion test;
    ``pixels`` and ``depths`` are those of the view's candidate points, the only ones the test reads: the mesh
    casts rays only where a surface is nearer than a point's depth minus ``cfg.delta`` (``MeshDepth``)."""
    if cfg.occlusion == "none":
        return lambda camera, render, pixels, depths: None
    if cfg.occlusion == "zbuffer":
        return lambda camera, render, pixels, depths: fill_depth_holes(render.depth, cfg.zbuffer_fill)
    from pc2d.fusion.mesh import MeshDepth, load_or_build_mesh

    normals = scene.normals if scene.has("normals") else None
    mesh = MeshDepth(*load_or_build_mesh(cache_dir, scene.points, normals, cfg.mesh_voxel, cfg.mesh_splat))

    def mesh_depth(camera: Any, render: Any, pixels: Tensor, depths: Tensor) -> Tensor:
        K = torch.as_tensor(camera.K, dtype=torch.float64)
        return mesh.depth(K, torch.as_tensor(camera.world_to_cam), camera.width, camera.height, pixels,
                          depths - cfg.delta).to(
            render.depth.device)

    return mesh_depth


def target_system(ensemble: Any, cfg: FusionConfig) -> Any:
    """The target taxonomy's ``ClassSystem``: the fusion's own, else the ensemble's."""
    from pc2d.taxonomy import get_system

    return get_system(cfg.taxonomy or ensemble.taxonomy)


def pseudo_label_scene(scene: Any, ensemble: Any, cfg: FusionConfig, device: str | torch.device = "cpu",
                       cache_dir: Path | None = None, progress: bool = False,
                       timings: dict[str, float] | None = None, prior: Tensor | None = None) -> FusionResult:
    """Pseudo-label every point of ``scene`` with ``ensemble`` (members: modality + model, or predictor_for; weight).

    ``prior`` (N, C), a 3D model's distributions of the scene's points (``fusion.prior``), is mixed into the
    vote with ``cfg.prior_weight``.

    ``cache_dir`` keeps the scene's occlusion mesh between runs; ``timings``, when given, receives the seconds
    (wall, and CPU as ``<phase>_cpu``) of the once-per-scene setup (cell index, occlusion mesh, accumulators)
    and of the per-view phases: rendering, the models, the occlusion depth maps and back-projection + voting.
    With culling on, the points are processed in cell order and the accumulators put back in scene order at
    the end.
    """
    from pc2d.render.config import RenderConfig

    device = torch.device(device)
    cfg = with_trained_views(cfg, ensemble)
    rcfg = RenderConfig(**cfg.render)
    views = inference_views(scene, cfg)
    points = to_tensor(np.array(scene.points, dtype=np.float32), device)  # a writable copy of the memory map
    timer = Timer(device)
    members = [(member_predictor(m, scene, rcfg, device, cfg.infer_scale, cfg.mask_scores == "normalised",
                                 cfg.infer_flip),
                member_weight(m, device)) for m in ensemble.members]
    dtype = autocast_dtype(cfg.amp, device)
    with timer.phase("setup"):
        cells = CellIndex(points, cfg.cull_cell) if cfg.cull_cell > 0 else None
        if cells is not None:
            points = cells.points
        depth_of = depth_source(cfg, scene, cache_dir)
        system = target_system(ensemble, cfg)
        acc = Accumulator(len(points), system.num_classes, device)
    bar = _progress(len(views), scene.name, progress)
    for start in range(0, len(views), cfg.batch_size):
        cams = [c for _, c in views[start:start + cfg.batch_size]]
        with timer.phase("render"):
            renders = [render_culled(points, cells, c, rcfg.image_point_size, rcfg.near, rcfg.far) for c in cams]
        with timer.phase("model"), autocast(dtype, device):
            probs = [(predict(renders, cams).float(), w) for predict, w in members]
        for b, (cam, r) in enumerate(zip(cams, renders)):
            with timer.phase("backproject"):
                P = torch.as_tensor(cam.projection_matrix(), dtype=torch.float32, device=device)
                pidx, pix, z = in_view(points, P, cam.width, cam.height, cfg.near, cfg.far,
                                       view_ranges(cells, cam, cfg.near, cfg.far, 1.0))
            with timer.phase("occlusion"):
                depth = depth_of(cam, r, pix, z)
            with timer.phase("backproject"):
                if depth is not None:
                    pidx, pix = occlusion_test(pidx, pix, z, depth, cfg.delta)
                _accumulate_view(acc, pidx, pix, [(p[b], w) for p, w in probs])
        bar.update(len(cams))
    bar.close()
    with timer.phase("finalize"):
        if cells is not None:
            acc.scatter_rows(cells.order)
        result = finalize(acc, np.asarray(scene.points), cfg.label_from, cfg.fill_unseen_k, cfg.smooth_k,
                          cfg.smooth_radius, cfg.smooth_self, cfg.confidence, prior, cfg.prior_weight,
                          cfg.write_distributions, cfg.object_voxel, system.thing_ids)
    if timings is not None:
        timings.update(timer.seconds)
    return result


def member_weight(member: Any, device: torch.device) -> float | Tensor:
    """A member's fusion weight: its ``weight``, times its per-class ``class_weights`` (a (C,) tensor) if any."""
    class_weights = getattr(member, "class_weights", None)
    if class_weights is None:
        return float(member.weight)
    return torch.as_tensor(class_weights, dtype=torch.float32, device=device) * float(member.weight)


def _accumulate_view(acc: Accumulator, point_index: Tensor, pixel_index: Tensor,
                     member_probs: list[tuple[Tensor, float | Tensor]]) -> None:
    """Add one view's member scores (C, H, W each) to the points it sees (indices from the occlusion test)."""
    C = member_probs[0][0].shape[0]
    flat = [p.reshape(C, -1).T.contiguous() for p, _ in member_probs]  # (H*W, C): rows gather and argmax fast
    w0 = member_probs[0][1]
    combined = flat[0] if isinstance(w0, float) and w0 == 1.0 else flat[0] * w0
    for f, (_, w) in zip(flat[1:], member_probs[1:]):
        combined = combined.add(f, alpha=w) if isinstance(w, float) else combined.add(f * w)
    acc.add(point_index, pixel_index, combined, [f.argmax(1) for f in flat])


def _progress(total: int, name: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=f"views {name}", unit="view", leave=False, disable=not enabled)
