"""A preview mosaic: a few views per camera family (rows; object views last when the config draws them) in every
modality plus the label image (columns)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from pc2d.io import write_bytes
from pc2d.pc2d_datasets.config import PC2DConfig
from pc2d.pc2d_datasets.dataset import PC2DDataset, to_uint8
from pc2d.views.placement import FAMILIES, view_camera


def preview_mosaic(scene_dirs: Sequence[Path], modalities: Sequence[str], taxonomy: str, cfg: PC2DConfig,
                   per_family: int = 2, seed: int = 0, tile_width: int = 256) -> np.ndarray:
    """(H, W, 3) uint8 mosaic: ``per_family`` views of each family (first scene), columns = modalities + labels.

    Labels are coloured with the taxonomy's palette (empty pixels: the palette's class 0 colour, black for 255).
    """
    from pc2d.taxonomy import get_system

    palette = np.zeros((256, 3), dtype=np.uint8)
    pal = get_system(taxonomy).palette
    palette[: len(pal)] = pal
    datasets = [PC2DDataset(scene_dirs[:1], m, taxonomy, cfg, "train", seed) for m in modalities]
    scene = datasets[0].scenes[0]
    cams = [view_camera(np.asarray(scene.poses), family, j, per_family, datasets[0].placement(0), datasets[0].seed,
                        scene.name) for family in FAMILIES for j in range(per_family)]
    if datasets[0].has_object_views(0):  # the object views' rows last
        cams += [datasets[0].object_view(0, np.random.default_rng([seed, j])).camera for j in range(per_family)]
    rows = []
    for cam in cams:
        views = [ds.render_view(0, cam) for ds in datasets]
        tiles = [to_uint8(image).numpy() for image, _ in views]
        tiles.append(palette[views[0][1].clamp(0, 255).numpy()])
        rows.append(np.concatenate([_fit(t, tile_width) for t in tiles], axis=1))
    return np.concatenate(rows, axis=0)


def write_preview(path: Path, mosaic: np.ndarray) -> Path:
    """Save the mosaic as a PNG (atomically)."""
    buf = io.BytesIO()
    Image.fromarray(mosaic).save(buf, format="PNG")
    write_bytes(path, buf.getvalue())
    return Path(path)


def _fit(tile: np.ndarray, width: int) -> np.ndarray:
    """Resize a tile to ``width`` (nearest neighbour keeps label colours pure), with a 2-pixel white frame."""
    h, w = tile.shape[:2]
    im = Image.fromarray(tile).resize((width, max(1, round(h * width / w))), Image.NEAREST)
    out = np.full((im.height + 4, width + 4, 3), 255, dtype=np.uint8)
    out[2:-2, 2:-2] = np.asarray(im)
    return out
