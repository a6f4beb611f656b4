"""Exported PC2D datasets: PNG images, label PNGs and a JSON-lines manifest, readable by any 2D framework.

Layout of ``pc2d generate --out ROOT``::

    ROOT/info.json                 modality, taxonomy, class names, palette, empty-label value, config, seed
    ROOT/<split>/images/NNNNNNN.png   RGB uint8 image (the modality encoding of ``pc2d.render.modalities``)
    ROOT/<split>/labels/NNNNNNN.png   8-bit greyscale, no palette: pixel value = internal class id of the
                                      taxonomy (0 background); empty pixels 0, or 255 with ``empty_label=ignore``
    ROOT/<split>/manifest.jsonl    one JSON object per view: index, scene, family, modality, image, label
                                   (paths relative to the split folder), width, height, K (3x3 intrinsics),
                                   world_to_cam (4x4 extrinsics, OpenCV convention, scene frame)

Other frameworks read it as a plain segmentation dataset: e.g. mmsegmentation's ``BaseSegDataset`` with
``img_suffix=".png"``, ``seg_map_suffix=".png"``, ``reduce_zero_label=False``, ``ignore_index=255`` and the class
names of ``info.json`` (class 0 is background: train it, as the authors do, or exclude it from the metric).

Resumable: every PNG is written atomically, so a view whose two files exist is finished and skipped on a re-run;
the manifest (cheap: cameras only) is rewritten atomically at the end of each split.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image

from pc2d.config import to_dict
from pc2d.errors import ConfigError, DataError
from pc2d.io import write_bytes, write_json, write_text
from pc2d.pc2d_datasets.config import PC2DConfig
from pc2d.pc2d_datasets.dataset import PC2DDataset, from_uint8, to_uint8


def generate(scene_dirs: Sequence[Path], out: Path, modality: str, taxonomy: str, cfg: PC2DConfig, split: str,
             seed: int = 0, progress: bool = True) -> Path:
    """Export split ``split`` of the PC2D dataset of ``scene_dirs`` under ``out``; returns the manifest path."""
    from pc2d.rerun import output_lock

    ds = PC2DDataset(scene_dirs, modality, taxonomy, cfg, split, seed)
    with output_lock(out):
        _check_info(out, _info(ds, cfg, seed))
        return _export(ds, Path(out) / split, split, progress)


def _export(ds: PC2DDataset, root: Path, split: str, progress: bool) -> Path:
    """Render the views of ``ds`` not yet under ``root``, then write the split's manifest."""
    from tqdm import tqdm

    entries = []
    for i in tqdm(range(len(ds)), desc=f"generate {split} {ds.modality}", unit="view", disable=not progress):
        spec = ds.view(i)
        entry = _entry(ds, i, spec)
        image_path, label_path = root / entry["image"], root / entry["label"]
        if not (image_path.exists() and label_path.exists()):
            image, label = ds.render_view(spec.scene, spec.camera)
            write_bytes(image_path, _png(to_uint8(image).numpy(), "RGB"))
            write_bytes(label_path, _png(label.to(torch.uint8).numpy(), "L"))
        entries.append(entry)
    manifest = root / "manifest.jsonl"
    write_text(manifest, "".join(json.dumps(e) + "\n" for e in entries))
    return manifest


def _entry(ds: PC2DDataset, i: int, spec: Any) -> dict[str, Any]:
    name = f"{i:07d}.png"
    return {"index": i, "scene": ds.scenes[spec.scene].name, "family": spec.family, "modality": ds.modality,
            "image": f"images/{name}", "label": f"labels/{name}", **spec.camera.to_dict()}


def _info(ds: PC2DDataset, cfg: PC2DConfig, seed: int) -> dict[str, Any]:
    from pc2d.taxonomy import get_system

    system = get_system(ds.taxonomy)
    return {"modality": ds.modality, "taxonomy": system.name, "classes": system.classes,
            "palette": system.palette.tolist(), "empty_label": cfg.render.empty_label,
            "empty_value": ds.empty_label, "seed": seed, "config": to_dict(cfg)}


def _check_info(out: Path, info: dict[str, Any]) -> None:
    """Write ``info.json``, or check that an existing one has the same settings (safe resume)."""
    path = Path(out) / "info.json"
    from pc2d.rerun import changes, json_like, read_record

    old = read_record(path)
    if old is not None:
        diff = changes(old, json_like(info))
        if diff:
            raise ConfigError(f"{path}: this folder was generated with other settings ({'; '.join(diff[:4])}); "
                              "use a new --out")
        return
    write_json(path, info)


def _png(pixels: np.ndarray, mode: str) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels), mode=mode).save(buf, format="PNG")
    return buf.getvalue()


class ExportedPC2D(torch.utils.data.Dataset):
    """An exported split read back into the same items as ``PC2DDataset`` (image, label, scene, family)."""

    def __init__(self, root: str | Path, split: str = "train"):
        self.root = Path(root) / split
        manifest = self.root / "manifest.jsonl"
        if not manifest.exists():
            raise DataError(manifest, "no manifest: not an exported PC2D split (run `pc2d generate`)")
        self.entries = [json.loads(line) for line in manifest.read_text().splitlines() if line.strip()]
        info = Path(root) / "info.json"
        self.info = json.loads(info.read_text()) if info.exists() else {}

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, i: int) -> dict[str, Any]:
        e = self.entries[i]
        image = from_uint8(torch.from_numpy(_read_png(self.root / e["image"], "RGB")))
        label = torch.from_numpy(_read_png(self.root / e["label"], "L").astype(np.int64))
        return {"image": image, "label": label, "scene": e["scene"], "family": e["family"]}


def _read_png(path: Path, mode: str) -> np.ndarray:
    try:
        with Image.open(path) as im:
            if im.mode != mode:
                raise DataError(path, f"expected a {mode} PNG, found mode {im.mode}")
            return np.array(im)
    except OSError as e:
        raise DataError(path, f"cannot read image: {e}") from e
