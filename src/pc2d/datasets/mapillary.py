"""Mapillary Vistas v1.2 (66 classes): a reader for users who have it, mapped into the ``rare`` taxonomy.

Expected folder (the official download unpacked)::

    <root>/config_v1.2.json                 {"labels": [{"readable": "Bird", "color": [r, g, b], ...}, ... 66]}
    <root>/{training,validation}/images/<key>.jpg
    <root>/{training,validation}/v1.2/labels/<key>.png   palette PNG, pixel value = class id 0..65
                                                         (RGB-coded label PNGs are decoded through the colours)

The mappings are the authors' ``remove_classes_mapillary_bg_*`` converters (docs/paper-fidelity.md, "Rare classes"):
``rare`` keeps traffic signs (49 back, 50 front) and road markings (23, 24 lane markings, 8 crosswalk-plain);
``uda`` and ``ext`` are the 12- and 16-class columns, kept as lookup arrays for completeness.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pc2d.errors import DataError

NAMES: tuple[str, ...] = (
    "Bird", "Ground Animal", "Curb", "Fence", "Guard Rail", "Barrier", "Wall", "Bike Lane", "Crosswalk - Plain",
    "Curb Cut", "Parking", "Pedestrian Area", "Rail Track", "Road", "Service Lane", "Sidewalk", "Bridge", "Building",
    "Tunnel", "Person", "Bicyclist", "Motorcyclist", "Other Rider", "Lane Marking - Crosswalk",
    "Lane Marking - General", "Mountain", "Sand", "Sky", "Snow", "Terrain", "Vegetation", "Water", "Banner", "Bench",
    "Bike Rack", "Billboard", "Catch Basin", "CCTV Camera", "Fire Hydrant", "Junction Box", "Mailbox", "Manhole",
    "Phone Booth", "Pothole", "Street Light", "Pole", "Traffic Sign Frame", "Utility Pole", "Traffic Light",
    "Traffic Sign (Back)", "Traffic Sign (Front)", "Trash Can", "Bicycle", "Boat", "Bus", "Car", "Caravan",
    "Motorcycle", "On Rails", "Other Vehicle", "Trailer", "Truck", "Wheeled Slow", "Car Mount", "Ego Vehicle",
    "Unlabeled",
)
NUM_CLASSES = len(NAMES)

#: Target class names of each mapping (index = target id).
TARGET_CLASSES: dict[str, tuple[str, ...]] = {
    "rare": ("background", "traffic_sign", "road_marking"),
    "uda": ("background", "car", "bicycle", "motorcycle", "truck", "other vehicle", "person", "drivable",
            "sidewalk", "terrain", "vegetation", "manmade"),
    "ext": ("background", "road", "sidewalk", "building", "vegetation", "terrain", "sky", "road marking",
            "traffic sign", "traffic light", "pothole", "manhole", "street light", "pole", "vehicle", "wall"),
}


def _rare_lut() -> np.ndarray:
    lut = np.zeros(NUM_CLASSES, dtype=np.int64)
    lut[[49, 50]] = 1
    lut[[8, 23, 24]] = 2
    return lut


#: Lookup arrays, Mapillary v1.2 id -> target id (the authors' converters).
LUTS: dict[str, np.ndarray] = {
    "rare": _rare_lut(),
    "uda": np.array([0, 0, 8, 11, 11, 11, 11, 7, 7, 7, 7, 7, 7, 7, 7, 8, 11, 11, 11, 6, 2, 3, 3, 7, 7, 9, 9, 0, 9,
                     9, 10, 0, 11, 11, 11, 11, 7, 11, 11, 11, 11, 7, 11, 11, 11, 11, 11, 11, 11, 11, 11, 11, 2, 0, 5,
                     1, 1, 3, 5, 5, 5, 4, 0, 0, 0, 0], dtype=np.int64),
    "ext": np.array([0, 0, 2, 15, 15, 15, 15, 1, 7, 1, 1, 2, 1, 1, 1, 2, 3, 3, 3, 0, 14, 14, 14, 7, 7, 5, 5, 6, 5,
                     5, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 11, 0, 10, 12, 13, 13, 13, 9, 8, 8, 0, 0, 0, 0, 14, 14, 14,
                     14, 14, 14, 14, 0, 0, 0, 0], dtype=np.int64),
}


def mapping(target: str) -> np.ndarray:
    """The Mapillary v1.2 -> ``target`` lookup array (``rare``, ``uda`` or ``ext``)."""
    if target not in LUTS:
        raise DataError(None, f"no Mapillary mapping to {target!r}; known: {', '.join(LUTS)}")
    return LUTS[target]


def read_config(root: str | Path) -> list[dict]:
    """Read ``config_v1.2.json`` and check it is the 66-class v1.2 label set this mapping was written for."""
    path = Path(root) / "config_v1.2.json"
    if not path.exists():
        raise DataError(path, "Mapillary Vistas config not found (expected the v1.2 download)")
    try:
        labels = json.loads(path.read_text())["labels"]
    except (ValueError, KeyError) as e:
        raise DataError(path, f"not a Mapillary config ({e})") from e
    if len(labels) != NUM_CLASSES:
        raise DataError(path, f"has {len(labels)} labels; v1.2 has {NUM_CLASSES}")
    readable = [str(label.get("readable", "")).lower() for label in labels]
    wrong = [f"{i}: {r!r}" for i, (r, n) in enumerate(zip(readable, NAMES)) if r != n.lower()]
    if wrong:
        raise DataError(path, f"label names differ from v1.2 at {', '.join(wrong[:5])}")
    return labels


def samples(root: str | Path, split: str = "training") -> list[tuple[Path, Path]]:
    """(image, label PNG) pairs of one split, sorted by key; every image must have its label."""
    base = Path(root) / split
    images = sorted((base / "images").glob("*.jpg"))
    if not images:
        raise DataError(base / "images", "no .jpg images")
    pairs = [(im, base / "v1.2" / "labels" / f"{im.stem}.png") for im in images]
    missing = [str(lab) for _, lab in pairs if not lab.exists()]
    if missing:
        raise DataError(missing[0], f"label PNG missing ({len(missing)} of {len(pairs)} images have none)")
    return pairs


def colour_lut(labels: list[dict]) -> np.ndarray:
    """(2**24,) int64 lookup from packed RGB to class id (-1 for colours not in the config)."""
    lut = np.full(1 << 24, -1, dtype=np.int64)
    colours = np.array([label["color"] for label in labels], dtype=np.int64)
    lut[(colours[:, 0] << 16) | (colours[:, 1] << 8) | colours[:, 2]] = np.arange(len(labels))
    return lut


def read_label(path: str | Path, colours: np.ndarray | None = None) -> np.ndarray:
    """A label PNG as (H, W) int64 class ids 0..65; palette/grey PNGs as they are, RGB ones through ``colours``."""
    from PIL import Image

    path = Path(path)
    with Image.open(path) as im:
        mode = im.mode
        a = np.asarray(im).astype(np.int64)
    if mode in ("RGB", "RGBA"):
        if colours is None:
            raise DataError(path, "RGB label PNG needs the config colours to decode")
        a = colours[(a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2]]
        if (a < 0).any():
            raise DataError(path, "has colours that are not in config_v1.2.json")
    bad = (a < 0) | (a >= NUM_CLASSES)
    if bad.any():
        raise DataError(path, f"class ids outside 0..{NUM_CLASSES - 1}: {sorted(np.unique(a[bad]).tolist())[:10]}")
    return a
