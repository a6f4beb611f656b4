"""Figures people look at instead of reading numbers: label views of clouds, IoU charts, mosaics."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from pc2d.io import atomic_path


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an (H, W, 3) uint8 image as PNG atomically."""
    from PIL import Image

    path = Path(path)
    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(image)).save(tmp, format="PNG")
    return path


def colorize(labels: np.ndarray, palette: np.ndarray) -> np.ndarray:
    """(N,) internal ids -> (N, 3) uint8 colours (ids outside the palette are black)."""
    labels = np.asarray(labels, dtype=np.int64)
    lut = np.zeros((max(len(palette), int(labels.max(initial=0)) + 1), 3), np.uint8)
    lut[: len(palette)] = palette
    return lut[np.clip(labels, 0, None)] * (labels >= 0)[:, None].astype(np.uint8)


def bev_image(points: np.ndarray, colors: np.ndarray, resolution: float = 0.2,
              extent: tuple[float, float, float, float] | None = None,
              background: int = 255) -> np.ndarray:
    """Top view raster: each pixel shows the colour of its highest point (the way people look at a map)."""
    xyz = np.asarray(points, dtype=np.float32)
    if extent is None:
        extent = (float(xyz[:, 0].min()), float(xyz[:, 0].max()), float(xyz[:, 1].min()), float(xyz[:, 1].max()))
    x0, x1, y0, y1 = extent
    w = max(1, int(np.ceil((x1 - x0) / resolution)) + 1)
    h = max(1, int(np.ceil((y1 - y0) / resolution)) + 1)
    col = ((xyz[:, 0] - x0) / resolution).astype(np.int64)
    row = ((y1 - xyz[:, 1]) / resolution).astype(np.int64)
    ok = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    order = np.argsort(xyz[ok, 2], kind="stable")  # later (higher) points overwrite lower ones
    img = np.full((h, w, 3), background, np.uint8)
    img[row[ok][order], col[ok][order]] = np.asarray(colors)[ok][order]
    return img


def label_panels(points: np.ndarray, label_sets: Mapping[str, np.ndarray], palette: np.ndarray,
                 class_names: Sequence[str], path: str | Path, resolution: float = 0.25) -> Path:
    """Side-by-side top views of one cloud coloured by several labellings (e.g. GT / pseudo-label / prediction)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    xyz = np.asarray(points)
    extent = (float(xyz[:, 0].min()), float(xyz[:, 0].max()), float(xyz[:, 1].min()), float(xyz[:, 1].max()))
    n = len(label_sets)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 5.5), squeeze=False)
    for ax, (title, labels) in zip(axes[0], label_sets.items()):
        ax.imshow(bev_image(xyz, colorize(labels, palette), resolution, extent))
        ax.set_title(title)
        ax.axis("off")
    handles = [Patch(color=np.asarray(palette[i]) / 255.0, label=name) for i, name in enumerate(class_names) if i > 0]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return _save_fig(fig, path)


def iou_chart(methods: Mapping[str, Mapping[str, float]], class_names: Sequence[str], path: str | Path,
              title: str = "Per-class IoU (%)") -> Path:
    """Grouped bar chart of per-class IoU for several methods, with mIoU in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(class_names)
    k = len(methods)
    width = 0.8 / max(k, 1)
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(names) + 2), 4.5))
    x = np.arange(len(names))
    for j, (method, iou) in enumerate(methods.items()):
        vals = np.array([iou.get(c, np.nan) for c in names], dtype=float)
        miou = np.nanmean(vals) if np.isfinite(vals).any() else float("nan")
        ax.bar(x + (j - (k - 1) / 2) * width, np.nan_to_num(vals), width, label=f"{method} ({miou:.1f})")
    ax.set_xticks(x, names, rotation=35, ha="right")
    ax.set_ylim(0, 100)
    ax.set_ylabel("IoU (%)")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return _save_fig(fig, path)


def confusion_chart(matrices: Mapping[str, np.ndarray], class_names: Sequence[str], path: str | Path,
                    title: str = "Ground truth -> prediction (% of each row)") -> Path:
    """One heat map per method of a (K+1, K+1) confusion matrix (class 0 first, as ``metrics`` counts it): rows are
    the labelled classes 1..K, each normalised to 100 %, columns every prediction (class 0 as "ignored")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(class_names)
    fig, axes = plt.subplots(1, len(matrices), figsize=(6.2 * len(matrices), 5.6), squeeze=False)
    for ax, (method, cm) in zip(axes[0], matrices.items()):
        rows = np.asarray(cm, dtype=float)[1:]
        share = 100.0 * rows / np.maximum(rows.sum(1, keepdims=True), 1.0)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=100)
        for (i, j), v in np.ndenumerate(share):
            if v >= 1:
                ax.text(j, i, f"{v:.0f}", ha="center", va="center", fontsize=7,
                        color="white" if v > 60 else "black")
        ax.set_xticks(range(len(names) + 1), ["ignored", *names], rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.set_xlabel("prediction")
        ax.set_ylabel("ground truth")
        ax.set_title(method, fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save_fig(fig, path)


def timings_chart(spans: Mapping[str, Sequence[float]], path: str | Path) -> Path:
    """The run's time line: one bar per stage from its start to its end (seconds), so that stages run side by
    side show as overlapping bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 0.4 * len(spans) + 1.2))
    stages = list(spans)
    ax.barh(stages, [spans[s][1] - spans[s][0] for s in stages], left=[spans[s][0] for s in stages])
    ax.invert_yaxis()
    ax.set_xlabel("seconds since the first stage started")
    fig.tight_layout()
    return _save_fig(fig, path)


def _save_fig(fig, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
