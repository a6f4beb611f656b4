"""Class systems and mapping tables (tables T1-T6 of the paper's released converter), as lookup arrays.

Raw systems are the ids a dataset stores on disk (SemanticKITTI 0..259, nuScenes lidarseg 0..31, SynLiDAR
0..32) or a 2D model predicts (Cityscapes' 19 train ids, not one of the paper's tables). Target systems are
what models learn and metrics report: ids 0..K-1 with 0 = ignore/background (never reported). Each raw system
is one table below: a row per raw id with its name, its colour and its target id in every target system it
maps to. The tables are data; ``get_mapping`` turns a column into a lookup array.

``common10`` (alias ``dglss``, the name in the authors' code) is the paper's 10-class NS<->SK space; ``uda`` is
the authors' 12-class variant with manmade; ``sk19`` the SemanticKITTI learning map; ``ns16`` the nuScenes
lidarseg challenge classes; ``rare`` the rare-class experiment (traffic sign, road marking).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from pc2d.errors import ConfigError, DataError

# raw id, name, colour (SemanticKITTI: semantic-kitti.yaml color_map, which is BGR), target ids per column.
_SEMANTICKITTI = """
id   name                   b   g   r    common10 uda sk19 rare
0    unlabeled              0   0   0    0   0   0   0
1    outlier                0   0   255  0   0   0   0
10   car                    245 150 100  1   1   1   0
11   bicycle                245 230 100  2   2   2   0
13   bus                    250 80  100  5   5   5   0
15   motorcycle             150 60  30   3   3   3   0
16   on-rails               255 0   0    5   5   5   0
18   truck                  180 30  80   4   4   4   0
20   other-vehicle          255 0   0    5   5   5   0
30   person                 30  30  255  6   6   6   0
31   bicyclist              200 40  255  0   2   7   0
32   motorcyclist           90  30  150  0   3   8   0
40   road                   255 0   255  7   7   9   0
44   parking                255 150 255  7   7   10  0
48   sidewalk               75  0   75   8   8   11  0
49   other-ground           75  0   175  0   9   12  0
50   building               0   200 255  0   11  13  0
51   fence                  50  120 255  0   11  14  0
52   other-structure        0   150 255  0   11  0   0
60   lane-marking           170 255 150  7   7   9   2
70   vegetation             0   175 0    10  10  15  0
71   trunk                  0   60  135  10  10  16  0
72   terrain                80  240 150  9   9   17  0
80   pole                   150 240 255  0   11  18  0
81   traffic-sign           0   0   255  0   0   19  1
99   other-object           255 255 50   0   11  0   0
252  moving-car             245 150 100  1   1   1   0
253  moving-bicyclist       200 40  255  0   2   7   0
254  moving-person          30  30  255  6   6   6   0
255  moving-motorcyclist    90  30  150  0   3   8   0
256  moving-on-rails        255 0   0    5   5   5   0
257  moving-bus             250 80  100  5   5   5   0
258  moving-truck           180 30  80   4   4   4   0
259  moving-other-vehicle   255 0   0    5   5   5   0
"""

# nuScenes lidarseg categories in official index order; colours (RGB) from the devkit's colour map.
_NUSCENES = """
id   name                                  r   g   b    common10 uda ns16
0    noise                                 0   0   0    0   0   0
1    animal                                70  130 180  0   0   0
2    human.pedestrian.adult                0   0   230  6   6   7
3    human.pedestrian.child                135 206 235  6   6   7
4    human.pedestrian.construction_worker  100 149 237  6   6   7
5    human.pedestrian.personal_mobility    219 112 147  0   0   0
6    human.pedestrian.police_officer       0   0   128  6   6   7
7    human.pedestrian.stroller             240 128 128  0   0   0
8    human.pedestrian.wheelchair           138 43  226  0   0   0
9    movable_object.barrier                112 128 144  0   11  1
10   movable_object.debris                 210 105 30   0   11  0
11   movable_object.pushable_pullable      105 105 105  0   11  0
12   movable_object.trafficcone            47  79  79   0   11  8
13   static_object.bicycle_rack            188 143 143  0   11  0
14   vehicle.bicycle                       220 20  60   2   2   2
15   vehicle.bus.bendy                     255 127 80   5   5   3
16   vehicle.bus.rigid                     255 69  0    5   5   3
17   vehicle.car                           255 158 0    1   1   4
18   vehicle.construction                  233 150 70   5   5   5
19   vehicle.emergency.ambulance           255 83  0    0   5   0
20   vehicle.emergency.police              255 215 0    0   5   0
21   vehicle.motorcycle                    255 61  99   3   3   6
22   vehicle.trailer                       255 140 0    5   4   9
23   vehicle.truck                         255 99  71   4   4   10
24   flat.driveable_surface                0   207 191  7   7   11
25   flat.other                            175 0   75   0   9   12
26   flat.sidewalk                         75  0   75   8   8   13
27   flat.terrain                          112 180 60   9   9   14
28   static.manmade                        222 184 135  0   11  15
29   static.other                          255 228 196  0   11  0
30   static.vegetation                     0   175 0    10  10  16
31   vehicle.ego                           255 240 245  0   0   0
"""

# SynLiDAR raw ids (no official colours: each id takes the colour of the sk19 class it maps to).
_SYNLIDAR = """
id   name              common10 sk19
0    unlabeled         0        0
1    car               1        1
2    pick-up           4        4
3    truck             4        4
4    bus               5        5
5    bicycle           2        2
6    motorcycle        3        3
7    other-vehicle     5        5
8    road              7        9
9    sidewalk          8        11
10   parking           7        10
11   other-ground      0        12
12   female            6        6
13   male              6        6
14   kid               6        6
15   crowd             6        6
16   bicyclist         0        7
17   motorcyclist      0        8
18   building          0        13
19   other-structure   0        0
20   vegetation        10       15
21   trunk             10       16
22   terrain           9        17
23   traffic-sign      0        19
24   pole              0        18
25   traffic-cone      0        0
26   fence             0        14
27   garbage-can       0        0
28   electric-box      0        0
29   table             0        0
30   chair             0        0
31   bench             0        0
32   other-object      0        0
"""

# Cityscapes' 19 train ids in their order (cityscapesScripts' labels.py, outside this repo): the classes of
# Cityscapes-trained 2D models (stage (a) of the ablation). Not the authors' table: each class maps as the
# SemanticKITTI class above that it matches, wall (Cityscapes: free-standing walls, a building's walls being
# building) as other-structure, traffic light as other-object, rider (Cityscapes: on a bicycle or a motorcycle)
# as bicyclist, train as on-rails; sky (no lidar point) to 0. No official colours here: each id takes the
# colour of the sk19 class it maps to.
_CITYSCAPES = """
id   name            common10 uda sk19
0    road            7        7   9
1    sidewalk        8        8   11
2    building        0        11  13
3    wall            0        11  0
4    fence           0        11  14
5    pole            0        11  18
6    traffic-light   0        11  0
7    traffic-sign    0        0   19
8    vegetation      10       10  15
9    terrain         9        9   17
10   sky             0        0   0
11   person          6        6   6
12   rider           0        2   7
13   car             1        1   1
14   truck           4        4   4
15   bus             5        5   5
16   train           5        5   5
17   motorcycle      3        3   3
18   bicycle         2        2   2
"""

TARGETS: dict[str, tuple[str, ...]] = {
    "common10": ("background", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "pedestrian",
                 "drivable-surface", "sidewalk", "terrain", "vegetation"),
    "uda": ("background", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "person", "drivable",
            "sidewalk", "terrain", "vegetation", "manmade"),
    "sk19": ("background", "car", "bicycle", "motorcycle", "truck", "other_vehicle", "pedestrian", "bicyclist",
             "motorcyclist", "road", "parking", "sidewalk", "other_ground", "building", "fence", "vegetation",
             "trunk", "terrain", "pole", "traffic_sign"),
    "ns16": ("background", "barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle", "pedestrian",
             "traffic_cone", "trailer", "truck", "driveable_surface", "other_flat", "sidewalk", "terrain",
             "manmade", "vegetation"),
    "rare": ("background", "traffic_sign", "road_marking"),
}
ALIASES = {"dglss": "common10"}
FOLDER = "folder"  # the raw system of a user's scan folder (pc2d.datasets.folder): target ids as they are
# The raw system whose colours a target system's palette borrows (at each class's representative raw id).
_PALETTE_SOURCE = {"common10": "semantickitti", "uda": "semantickitti", "sk19": "semantickitti",
                   "ns16": "nuscenes", "rare": "semantickitti"}
# table, colour columns ("bgr", "rgb", or a target system whose palette colours the raw ids)
_RAW_TABLES = {"semantickitti": (_SEMANTICKITTI, "bgr"), "nuscenes": (_NUSCENES, "rgb"),
               "synlidar": (_SYNLIDAR, "sk19"), "cityscapes": (_CITYSCAPES, "sk19")}


@dataclass(frozen=True)
class RawSystem:
    """The label ids a dataset stores on disk."""

    name: str
    ids: np.ndarray  # (R,) int64, ascending
    names: dict[int, str]
    palette: dict[int, tuple[int, int, int]]  # raw id -> RGB
    targets: dict[str, np.ndarray]  # target system -> (R,) int64 target id of each raw id
    unlabelled_id: int = 0

    def colors(self, raw_ids: np.ndarray) -> np.ndarray:
        """RGB uint8 colours of raw ids (unknown ids black)."""
        lut = np.zeros((int(self.ids.max()) + 1, 3), dtype=np.uint8)
        lut[self.ids] = np.array([self.palette[int(i)] for i in self.ids], dtype=np.uint8)
        raw_ids = np.asarray(raw_ids, dtype=np.int64)
        inside = (raw_ids >= 0) & (raw_ids < len(lut))
        out = np.zeros(raw_ids.shape + (3,), dtype=np.uint8)
        out[inside] = lut[raw_ids[inside]]
        return out


# The countable objects (Cityscapes' "things", nuScenes' detection classes) of every class system, by name_key:
# the classes whose instances the simulated world's floors count and whose objects the fusion may vote as one.
THING_CLASSES = {"car", "bicycle", "motorcycle", "truck", "other-vehicle", "pedestrian", "person", "bicyclist",
                 "motorcyclist", "bus", "construction-vehicle", "trailer"}


@dataclass(frozen=True)
class ClassSystem:
    """A target label space: ids 0..K-1, 0 = ignore/background."""

    name: str
    classes: list[str]
    palette: np.ndarray  # (K, 3) uint8 RGB

    @property
    def num_classes(self) -> int:
        """Number of classes including the ignore class 0."""
        return len(self.classes)

    @property
    def thing_ids(self) -> list[int]:
        """The ids of the thing classes (``THING_CLASSES``), ascending."""
        things = {name_key(n) for n in THING_CLASSES}
        return [i for i, n in enumerate(self.classes) if name_key(n) in things]


@dataclass(frozen=True)
class LabelMap:
    """Raw ids of one dataset -> internal ids of one target system, through a lookup array."""

    raw: str
    target: str
    lut: np.ndarray  # (max_raw_id + 1,) int64, -1 for ids the raw system does not know
    inverse: np.ndarray  # (K,) int64: one representative raw id per target class

    def __call__(self, raw_ids: np.ndarray, unknown: str = "error", path: str | Path | None = None) -> np.ndarray:
        """Map raw ids to target ids; unknown ids raise a DataError listing them, or map to 0 with 'ignore'."""
        if unknown not in ("error", "ignore"):
            raise ValueError(f"unknown must be 'error' or 'ignore', not {unknown!r}")
        raw_ids = np.asarray(raw_ids).astype(np.int64, copy=False)
        inside = (raw_ids >= 0) & (raw_ids < len(self.lut))
        out = np.full(raw_ids.shape, -1, dtype=np.int64)
        out[inside] = self.lut[raw_ids[inside]]
        bad = out < 0
        if bad.any():
            if unknown == "error":
                ids = np.unique(raw_ids[bad])
                shown = ", ".join(str(i) for i in ids[:20]) + (", ..." if len(ids) > 20 else "")
                raise DataError(path, f"{int(bad.sum())} labels have ids unknown to {self.raw}: {shown} "
                                      f"(pass unknown='ignore' to map them to {self.target} class 0)")
            out[bad] = 0
        return out


def _parse_table(text: str, colours: str) -> tuple[np.ndarray, list[str], np.ndarray | None, dict]:
    """Parse one raw-system table into ids, names, RGB colours (None if the table has none) and target columns."""
    header, *rows = [line.split() for line in text.strip().splitlines()]
    first_target = 5 if colours in ("bgr", "rgb") else 2
    ids = np.array([int(r[0]) for r in rows], dtype=np.int64)
    names = [r[1] for r in rows]
    rgb = None
    if first_target == 5:
        rgb = np.array([[int(v) for v in r[2:5]] for r in rows], dtype=np.uint8)
        rgb = rgb[:, ::-1] if colours == "bgr" else rgb
    targets = {col: np.array([int(r[first_target + j]) for r in rows], dtype=np.int64)
               for j, col in enumerate(header[first_target:])}
    return ids, names, rgb, targets


def _canonical(name: str) -> str:
    """Resolve aliases (``dglss`` -> ``common10``) and check the name."""
    name = ALIASES.get(name, name)
    if name not in TARGETS:
        raise ConfigError(f"unknown class system {name!r}; known: {', '.join(sorted([*TARGETS, *ALIASES]))}")
    return name


def raw_system_names() -> list[str]:
    """Names of the raw (dataset) systems."""
    return [*_RAW_TABLES, FOLDER]


def target_system_names() -> list[str]:
    """Names of the target systems (aliases not included)."""
    return list(TARGETS)


def _folder_system() -> RawSystem:
    """A user's scan folder has no label ids of its own: its files hold the target system's ids (identity)."""
    ids = np.arange(max(len(c) for c in TARGETS.values()), dtype=np.int64)
    palette = get_system("sk19").palette
    return RawSystem(name=FOLDER, ids=ids, names={int(i): f"class {i}" for i in ids},
                     palette={int(i): tuple(int(v) for v in palette[i % len(palette)]) for i in ids},
                     targets={t: np.where(ids < len(c), ids, -1) for t, c in TARGETS.items()})


@cache
def get_raw_system(name: str) -> RawSystem:
    """The raw label system of a dataset or 2D model: ``semantickitti``, ``nuscenes``, ``synlidar``, ``cityscapes``
    or ``folder``."""
    if name == FOLDER:
        return _folder_system()
    if name not in _RAW_TABLES:
        raise ConfigError(f"unknown raw label system {name!r}; known: {', '.join(raw_system_names())}")
    text, colours = _RAW_TABLES[name]
    ids, names, rgb, targets = _parse_table(text, colours)
    if rgb is None:
        rgb = get_system(colours).palette[targets[colours]]
    return RawSystem(
        name=name,
        ids=ids,
        names=dict(zip(ids.tolist(), names)),
        palette={int(i): tuple(int(v) for v in c) for i, c in zip(ids, rgb)},
        targets=targets,
    )


def name_key(name: str) -> str:
    """A class name without case, digits and punctuation: ``traffic light`` and ``traffic-light`` are one class."""
    return re.sub(r"[^a-z]", "", name.lower())


def _representatives(raw: RawSystem, target: str) -> np.ndarray:
    """One raw id per target class: the one whose name matches the class name, else the first that maps there.

    Used to write pseudo-labels in a dataset's native ids; class 0 gets the unlabelled raw id.
    """
    classes, column = TARGETS[target], raw.targets[target]
    inverse = np.full(len(classes), raw.unlabelled_id, dtype=np.int64)
    for k in range(1, len(classes)):
        members = raw.ids[column == k]
        if len(members):
            named = [i for i in members if name_key(raw.names[int(i)].split(".")[-1]) == name_key(classes[k])]
            inverse[k] = named[0] if named else members[0]
    return inverse


@cache
def get_mapping(raw: str, target: str) -> LabelMap:
    """The mapping table ``raw`` -> ``target`` as a lookup array (only the pairs the authors defined)."""
    system = get_raw_system(raw)
    target = _canonical(target)
    if target not in system.targets:
        raise ConfigError(f"no mapping from {raw} to {target}; {raw} maps to: {', '.join(system.targets)}")
    column = system.targets[target]
    lut = np.full(int(system.ids.max()) + 1, -1, dtype=np.int64)
    lut[system.ids] = column
    return LabelMap(raw=raw, target=target, lut=lut, inverse=_representatives(system, target))


@cache
def get_system(name: str) -> ClassSystem:
    """A target class system by name (``common10``/``dglss``, ``uda``, ``sk19``, ``ns16``, ``rare``)."""
    name = _canonical(name)
    source = get_raw_system(_PALETTE_SOURCE[name])
    palette = source.colors(get_mapping(source.name, name).inverse)
    palette[0] = 0
    return ClassSystem(name=name, classes=list(TARGETS[name]), palette=palette)
