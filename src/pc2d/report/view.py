"""``pc2d view``: a scene or a scan coloured by any label array, as one PNG (top view + perspective view)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pc2d.errors import DataError
from pc2d.report.figures import bev_image, colorize, save_png


def load_cloud(path: Path, labels: Path | None, taxonomy: str, dataset: str | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3), internal ids (N,)) of a scene folder or a scan ``.bin``, labelled by ``labels`` or GT."""
    from pc2d.taxonomy import get_mapping

    path = Path(path)
    if path.is_dir():
        from pc2d.scenes.scene import Scene

        scene = Scene.load(path)
        points, raw, system = np.asarray(scene.points), np.asarray(scene.labels), dataset or scene.dataset
    elif path.suffix == ".bin":
        from pc2d.datasets.semantickitti import read_labels, read_points

        points4 = read_points(path)
        points, system = points4[:, :3], dataset or "semantickitti"
        gt = path.parent.parent / "labels" / f"{path.stem}.label"
        raw = (read_labels(gt, len(points4)) & 0xFFFF) if gt.exists() else np.zeros(len(points4), np.int64)
    else:
        raise DataError(path, "expected a prepared scene folder or a scan .bin file")
    if labels is None:
        return points, get_mapping(system, taxonomy)(raw, "ignore", path)
    labels = Path(labels)
    if labels.suffix == ".npy":
        ids = np.load(labels).astype(np.int64)
    elif labels.suffix == ".label":
        from pc2d.datasets.semantickitti import read_labels

        ids = get_mapping(system, taxonomy)(read_labels(labels, len(points)) & 0xFFFF, "ignore", labels)
    else:
        raise DataError(labels, "labels must be a .npy of internal ids or a .label file")
    if len(ids) != len(points):
        raise DataError(labels, f"has {len(ids)} labels but the cloud has {len(points)} points")
    return points, ids


def perspective_image(points: np.ndarray, colors: np.ndarray, width: int = 800, height: int = 500) -> np.ndarray:
    """A view from behind and above the cloud's centre, looking along +x (the way a driver looks ahead)."""
    import torch

    from pc2d.render.zbuffer import render
    from pc2d.views.camera import Camera, look_at, pinhole

    lo, hi = np.percentile(points, 2, axis=0), np.percentile(points, 98, axis=0)
    centre = (lo + hi) / 2
    span = float(np.linalg.norm(hi[:2] - lo[:2]))
    eye = centre + np.array([-0.6 * span, -0.25 * span, 0.35 * span])
    cam = Camera(pinhole(width, height, 70.0), look_at(eye, centre, np.array([0.0, 0.0, 1.0])), width, height)
    r = render(torch.from_numpy(np.array(points, dtype=np.float32)), cam, point_size=2,
               near=0.1, far=10 * span + 100)
    img = np.full((height, width, 3), 255, np.uint8)
    idx = r.index.numpy()
    img[idx >= 0] = colors[idx[idx >= 0]]
    return img


def view_png(path: Path, out: Path, labels: Path | None = None, taxonomy: str = "common10",
             dataset: str | None = None) -> Path:
    """Write the top view and the perspective view side by side."""
    from pc2d.taxonomy import get_system

    points, ids = load_cloud(path, labels, taxonomy, dataset)
    colors = colorize(ids, get_system(taxonomy).palette)
    persp = perspective_image(points, colors)
    top = bev_image(points, colors, resolution=max(0.05, float(np.ptp(points[:, 0])) / 800))
    h = persp.shape[0]
    scale = h / top.shape[0]
    rows = np.minimum((np.arange(h) / scale).astype(int), top.shape[0] - 1)
    cols = np.minimum((np.arange(max(1, int(top.shape[1] * scale))) / scale).astype(int), top.shape[1] - 1)
    return save_png(np.concatenate([top[rows][:, cols], persp], axis=1), out)
