"""The on-the-fly PC2D dataset: item i is a view rendered deterministically from (seed, split, i), no disk.

Images are quantised to 8 bits (``round(255 x) / 255``) so that an item equals what ``pc2d generate`` writes
to PNG and ``ExportedPC2D`` reads back, bit for bit.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pc2d.pc2d_datasets.config import PC2DConfig, check_split
from pc2d.render.modalities import check_modality, empty_label_value, label_image, modality_image, point_features
from pc2d.render.cull import CellIndex, render_culled
from pc2d.scenes.scene import Scene
from pc2d.views.camera import Camera
from pc2d.views.placement import FAMILIES, heading_vectors, object_camera, scene_placement, view_camera


@dataclass
class ViewSpec:
    """Which view item i is: its scene (index into the dataset's scenes), family and camera."""

    scene: int
    family: str
    camera: Camera


@dataclass
class SceneTensors:
    """A scene ready to render: points, the modality's per-point colours and internal labels, as tensors, and
    optionally the points' cell index for culled renders."""

    points: torch.Tensor
    features: torch.Tensor
    labels: torch.Tensor
    cells: CellIndex | None = None


class PC2DDataset(torch.utils.data.Dataset):
    """Rendered views of labelled scenes: ``{"image": (3,H,W) float32, "label": (H,W) int64, "scene", "family"}``.

    ``scene_dirs`` are prepared scene folders (``pc2d prepare``); their raw labels (``meta["dataset"]`` names the
    raw system) are mapped to ``taxonomy``. See ``PC2DConfig`` for the two sampling modes.
    """

    def __init__(self, scene_dirs: Sequence[str | Path], modality: str, taxonomy: str = "common10",
                 cfg: PC2DConfig | None = None, split: str = "train", seed: int = 0, device: str = "cpu"):
        from pc2d.taxonomy import get_system

        check_modality(modality)
        check_split(split)
        if not scene_dirs:
            raise ValueError("PC2DDataset needs at least one scene")
        self.cfg = cfg or PC2DConfig()
        self.scenes = [Scene.load(d) for d in scene_dirs]
        self.modality, self.split, self.device = modality, split, device
        self.taxonomy = get_system(taxonomy).name
        self.seed = 2 * int(seed) + (split == "val")  # train and val never share a view
        self.counts = self.cfg.counts(split)
        self.per_scene = sum(self.counts.values())
        self.random = self.cfg.split_length(split) > 0
        self.length = self.cfg.split_length(split) or self.per_scene * len(self.scenes)
        if self.per_scene == 0 and self.length:
            raise ValueError(f"PC2DDataset: no views per scene for split {split!r}")
        self.empty_label = empty_label_value(self.cfg.render.empty_label)
        self._headings = [heading_vectors(np.asarray(s.poses), self.cfg.views.heading_axis) for s in self.scenes]
        self._placements = [replace(self.cfg.views, **scene_placement(s.meta)) for s in self.scenes]
        self._cache: OrderedDict[int, SceneTensors] = OrderedDict()
        use_objects = self.random and split == "train" and self.cfg.objects.share > 0
        self._objects = [object_points(s, self.taxonomy, self.cfg.objects.classes) for s in self.scenes] \
            if use_objects else []

    def __len__(self) -> int:
        return self.length

    def placement(self, scene: int) -> Any:
        """The camera placement of scene ``scene``: the config's, with the sensor height the scene recorded."""
        return self._placements[scene]

    def view(self, i: int) -> ViewSpec:
        """The scene, family and camera of item ``i`` (cheap: no rendering)."""
        if not 0 <= i < self.length:
            raise IndexError(f"item {i} out of range for a dataset of {self.length}")
        if self.random:
            rng = np.random.default_rng([self.seed, int(i)])
            scene = int(rng.integers(len(self.scenes)))
            if self.has_object_views(scene) and rng.random() < self.cfg.objects.share:
                return self.object_view(scene, rng)
            p = np.array([self.counts[f] for f in FAMILIES], dtype=np.float64)
            family, index, count = FAMILIES[int(rng.choice(len(FAMILIES), p=p / p.sum()))], int(i), 1
        else:
            scene, r = divmod(int(i), self.per_scene)
            bounds = np.cumsum([self.counts[f] for f in FAMILIES])
            k = int(np.searchsorted(bounds, r, side="right"))
            family, index, count = FAMILIES[k], int(r - (bounds[k - 1] if k else 0)), self.counts[FAMILIES[k]]
        s = self.scenes[scene]
        cam = view_camera(np.asarray(s.poses), family, index, count, self.placement(scene), self.seed, s.name,
                          self._headings[scene])
        return ViewSpec(scene=scene, family=family, camera=cam)

    def has_object_views(self, scene: int) -> bool:
        """Whether random samples of ``scene`` may be object views (``cfg.objects.share`` > 0, random training
        samples, a scene with points of a thing class)."""
        return bool(self._objects and self._objects[scene])

    def object_view(self, scene: int, rng: np.random.Generator) -> ViewSpec:
        """An object view of ``scene``: a class drawn uniformly among its thing classes, then one of its points."""
        points = self._objects[scene]
        chosen = points[int(rng.integers(len(points)))]
        target = self.scenes[scene].points[int(chosen[rng.integers(len(chosen))])]
        cam = object_camera(target, np.asarray(self.scenes[scene].poses), self.placement(scene), rng)
        return ViewSpec(scene=scene, family="object", camera=cam)

    def __getitem__(self, i: int) -> dict[str, Any]:
        spec = self.view(i)
        image, label = self.render_view(spec.scene, spec.camera)
        return {"image": image, "label": label, "scene": self.scenes[spec.scene].name, "family": spec.family}

    def render_view(self, scene: int, camera: Camera) -> tuple[torch.Tensor, torch.Tensor]:
        """(3, H, W) float32 image quantised to 8 bits and (H, W) int64 label image of one camera."""
        data, rc = self.scene_tensors(scene), self.cfg.render
        r_img = render_culled(data.points, data.cells, camera, rc.image_point_size, rc.near, rc.far)
        r_lab = r_img if rc.label_point_size == rc.image_point_size else render_culled(
            data.points, data.cells, camera, rc.label_point_size, rc.near, rc.far)
        image = modality_image(r_img, self.modality, data.features, camera, rc.depth_max, rc.normals_frame)
        return from_uint8(to_uint8(image)), label_image(r_lab, data.labels, self.empty_label)

    def scene_tensors(self, scene: int) -> SceneTensors:
        """The tensors of one scene, from a small LRU cache (``cfg.cache_scenes`` scenes)."""
        if scene in self._cache:
            self._cache.move_to_end(scene)
            return self._cache[scene]
        data = load_scene_tensors(self.scenes[scene], self.modality, self.taxonomy, self.cfg.voxel_size,
                                  self.device, self.cfg.cull_cell)
        self._cache[scene] = data
        while len(self._cache) > max(1, self.cfg.cache_scenes):
            self._cache.popitem(last=False)
        return data


def load_scene_tensors(scene: Scene, modality: str, taxonomy: str, voxel_size: float = 0.0,
                       device: str = "cpu", cull_cell: float = 0.0) -> SceneTensors:
    """Points, per-point modality colours and labels mapped to ``taxonomy``, optionally one point per voxel;
    with ``cull_cell`` > 0 the points are sorted into cells for culled renders (``render_culled``)."""
    from pc2d.scenes import voxel_downsample
    from pc2d.taxonomy import get_mapping

    labels = get_mapping(scene.dataset, taxonomy)(np.asarray(scene.labels), path=scene.root / "labels.npy")
    features = point_features(scene, modality, device)
    points = np.array(scene.points, dtype=np.float32)  # into memory (the scene's arrays are memory maps)
    if voxel_size > 0:
        keep, _ = voxel_downsample(points, voxel_size)
        points, labels = points[keep], labels[keep]
        features = features[torch.as_tensor(keep, device=device)] if len(features) else features
    pts = torch.as_tensor(np.ascontiguousarray(points), device=device)
    cells = CellIndex(pts, cull_cell) if cull_cell > 0 and len(pts) else None
    return SceneTensors(points=pts, features=features, labels=torch.as_tensor(labels, device=device), cells=cells)


def object_points(scene: Scene, taxonomy: str, classes: Sequence[str]) -> list[np.ndarray]:
    """Per thing class of ``classes`` that ``scene`` has (taxonomy names, "-" read as "_"), its point indices."""
    from pc2d.taxonomy import get_mapping, get_system

    names = [c.replace("-", "_") for c in get_system(taxonomy).classes]
    wanted = {c.replace("-", "_") for c in classes}
    ids = [k for k, name in enumerate(names) if k > 0 and name in wanted]
    labels = get_mapping(scene.dataset, taxonomy)(np.asarray(scene.labels), path=scene.root / "labels.npy")
    found = (np.flatnonzero(labels == k) for k in ids)
    return [idx.astype(np.int64) for idx in found if len(idx)]


def to_uint8(image: torch.Tensor) -> torch.Tensor:
    """(3, H, W) float in [0, 1] -> (H, W, 3) uint8 (round to nearest), the PNG's pixels."""
    return image.mul(255.0).round_().clamp_(0, 255).to(torch.uint8).permute(1, 2, 0).contiguous()


def from_uint8(pixels: torch.Tensor) -> torch.Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float32 in [0, 1]; the one conversion both dataset kinds use."""
    return pixels.permute(2, 0, 1).to(torch.float32).div_(255.0).contiguous()
