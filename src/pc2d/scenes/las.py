"""Export a prepared scene as LAS 1.2 for CloudCompare and other point-cloud viewers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pc2d.errors import DataError
from pc2d.io import atomic_path
from pc2d.scenes.scene import Scene


def export_las(scene: Scene, out: str | Path, labels: np.ndarray | None = None) -> Path:
    """Write ``scene`` (or the scene with other per-point ``labels``) to ``out`` as LAS 1.2.

    Point format 1 (3 with RGB); xyz scale 1e-4 m (0.1 mm) as in the authors' release; intensity = equalised
    intensity x 65535; gps_time = scan index; classification = label where it fits LAS's 5 bits (0..31,
    else 0); extra dimensions ``label`` (int32, every value) and ``scan_index`` keep the full information.
    """
    import laspy

    labels = np.asarray(scene.labels if labels is None else labels)
    if labels.shape != (scene.num_points,):
        raise DataError(out, f"labels have shape {labels.shape}, the scene has {scene.num_points} points")
    has_rgb = scene.has("rgb")
    header = laspy.LasHeader(point_format=3 if has_rgb else 1, version="1.2")
    pts = np.asarray(scene.points, dtype=np.float64)
    header.offsets = pts.min(axis=0) if len(pts) else np.zeros(3)
    header.scales = np.array([1e-4, 1e-4, 1e-4])
    header.add_extra_dims([laspy.ExtraBytesParams("label", np.int32), laspy.ExtraBytesParams("scan_index", np.int32)])
    las = laspy.LasData(header)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.intensity = np.clip(np.asarray(scene.intensity) * 65535, 0, 65535).astype(np.uint16)
    las.gps_time = np.asarray(scene.scan_index, dtype=np.float64)
    las.classification = np.where((labels >= 0) & (labels < 32), labels, 0).astype(np.uint8)
    las.label = labels.astype(np.int32)
    las.scan_index = np.asarray(scene.scan_index, dtype=np.int32)
    if has_rgb:
        rgb = np.asarray(scene.array("rgb"), dtype=np.uint16) * 257  # 0..255 -> 0..65535
        las.red, las.green, las.blue = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    out = Path(out)
    with atomic_path(out) as tmp:
        las.write(str(tmp))
    return out
