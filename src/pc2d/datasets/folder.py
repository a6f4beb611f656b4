"""Your own LiDAR recording as a dataset: a folder of per-scan files, optional poses, no labels.

Layout (``<root>`` is the folder; its name is the sequence name)::

    <root>/
      <scan>.bin | .pcd | .ply | .las | .laz   one scan per file, one type per folder, in natural name order
                                               (scan_2 before scan_10)
      poses.txt                                optional: one LiDAR pose (scan -> world) per scan, as KITTI
                                               3x4 rows (12 numbers) or TUM rows (t x y z qx qy qz qw);
                                               ``pc2d poses`` writes it (KISS-ICP) when it is missing

Each file maps to (N, 4) float32 x, y, z, intensity in the sensor frame: ``.bin`` is KITTI's float32 x, y, z,
intensity; ``.pcd`` (ASCII or binary, read with pypcd4), ``.ply`` (plyfile) and ``.las``/``.laz`` (laspy) take
their ``x, y, z`` fields and the first intensity-like field (``intensity``, ``i``, ``reflectivity``,
``remission``; LAS: ``intensity``); a file without one gets intensity 0. Per-point timestamps (``t``, ``time``,
``timestamp``, ``timestamps``; LAS: ``gps_time``), when every scan has them, let KISS-ICP deskew the scans. Intensity is divided by the sensor's
full scale (1, 255 or 65535), guessed from a few scans and printed unless given (``intensity_range``).

Predictions go back in the user's format (``write_labelled``): a ``classification`` field in LAS/LAZ, a
``label`` column (uint32) in PLY and PCD, a ``<scan>.label`` file (uint32) for ``.bin`` scans (not copied).
Inside pc2d the folder behaves as a one-sequence SemanticKITTI tree: pseudo-labels and predictions live in
``<pred>/sequences/<name>/predictions/<scan>.label`` (ids of the target taxonomy, the ``folder`` raw system).
"""

from __future__ import annotations

import re
import sys
from functools import cache, cached_property
from pathlib import Path

import numpy as np

from pc2d.datasets import semantickitti
from pc2d.errors import DataError
from pc2d.io import atomic_path, write_text

SUFFIXES = (".bin", ".pcd", ".ply", ".las", ".laz")
POSES_FILE = "poses.txt"
INTENSITY_FIELDS = ("intensity", "i", "reflectivity", "remission")
TIME_FIELDS = ("t", "time", "timestamp", "timestamps", "gps_time")  # per-point times: KISS-ICP deskews with them
INTENSITY_SCALES = (1.0, 255.0, 65535.0)
LABEL_FIELD = "label"
FAR_FROM_SENSOR = 1000.0  # m: a scan whose median point is farther is georeferenced, not in its sensor frame


# ---------------------------------------------------------------------------------------------- the folder
def _natural_key(path: Path) -> list:
    """Sort key that orders embedded numbers by value (scan_2 < scan_10), as recorders name their files."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def scan_files(root: str | Path) -> list[Path]:
    """The folder's scan files in natural order; one DataError when there are none or several types."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(root, "scan folder not found")
    files = sorted((p for p in root.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES), key=_natural_key)
    if not files:
        raise DataError(root, f"no scan files ({', '.join(SUFFIXES)})")
    kinds = sorted({_kind(p) for p in files})
    if len(kinds) > 1:
        odd = next(p for p in files if _kind(p) != _kind(files[0]))
        raise DataError(odd, f"the folder mixes scan types ({', '.join(kinds)}); keep one type per folder")
    return files


def _kind(path: Path) -> str:
    """The scan type of a file name; LAS and LAZ are one type (laspy reads both)."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise DataError(path, f"not a scan file type pc2d reads ({', '.join(SUFFIXES)})")
    return {".laz": ".las"}.get(suffix, suffix)


def sequence_names(root: str | Path) -> list[str]:
    """The one sequence of a folder: the folder's own name."""
    scan_files(root)
    return [sequence_name(root)]


def sequence_name(root: str | Path) -> str:
    """The name scenes and prediction trees use for the folder."""
    return Path(root).resolve().name or "scans"


# ---------------------------------------------------------------------------------------------- reading
def read_scan(path: str | Path) -> np.ndarray:
    """(N, 4) float32 x, y, z, raw intensity of one scan file (any supported type); errors name the file."""
    return read_scan_times(path)[0]


def read_scan_times(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The scan as ``read_scan`` gives it and its per-point timestamps (the first of ``TIME_FIELDS``), or None."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "scan file not found")
    reader = {".bin": _read_bin, ".pcd": _read_pcd, ".ply": _read_ply, ".las": _read_las}[_kind(path)]
    try:
        fields = reader(path)
    except DataError:
        raise
    except Exception as e:  # the libraries raise anything from ValueError to struct.error on a broken file
        raise DataError(path, f"cannot be read as {path.suffix.lower()} ({type(e).__name__}: {e})") from None
    points = _columns(path, fields)
    semantickitti.check_finite(path, points[:, :3])
    return points, _point_times(path, fields)


def _point_times(path: Path, fields: dict[str, np.ndarray]) -> np.ndarray | None:
    """The first time field, unless it is constant (LAS point formats 6+ always have a gps_time, often 0)."""
    name = next((f for f in TIME_FIELDS if f in fields), None)
    if name is None:
        return None
    times = np.asarray(fields[name], dtype=np.float64)
    if not np.isfinite(times).all():
        raise DataError(path, f"the {name} field has NaN/inf timestamps")
    return times if times.size and np.ptp(times) > 0 else None


def _columns(path: Path, fields: dict[str, np.ndarray]) -> np.ndarray:
    """Stack x, y, z and the first intensity-like field (zeros without one)."""
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise DataError(path, f"no {', '.join(missing)} field (fields: {', '.join(fields)})")
    xyz = [np.asarray(fields[c], dtype=np.float64) for c in "xyz"]
    centre = float(np.linalg.norm([np.median(v) if len(v) else 0.0 for v in xyz]))
    if centre > FAR_FROM_SENSOR:
        raise DataError(path, f"points lie {centre:.0f} m from the origin: each scan must be in its sensor frame "
                              "(georeferenced coordinates lose centimetres in float32; give the poses instead)")
    name = next((f for f in INTENSITY_FIELDS if f in fields), None)
    intensity = np.zeros(len(xyz[0])) if name is None else np.asarray(fields[name], dtype=np.float64)
    return np.stack([*xyz, intensity], axis=1).astype(np.float32)


def _read_bin(path: Path) -> dict[str, np.ndarray]:
    points = semantickitti.read_points(path)
    return dict(zip(("x", "y", "z", "intensity"), points.T))


def _read_pcd(path: Path) -> dict[str, np.ndarray]:
    from pypcd4 import PointCloud

    pc = PointCloud.from_path(path)
    return {f: pc.pc_data[f] for f in pc.fields}


def _read_ply(path: Path) -> dict[str, np.ndarray]:
    from plyfile import PlyData

    ply = PlyData.read(str(path))
    if "vertex" not in ply:
        raise DataError(path, "no vertex element")
    vertex = ply["vertex"].data
    return {f: vertex[f] for f in vertex.dtype.names}


def _read_las(path: Path) -> dict[str, np.ndarray]:
    import laspy

    las = laspy.read(path)
    names = ("x", "y", "z", "intensity", *(["gps_time"] if "gps_time" in las.point_format.dimension_names else []))
    return {f: np.asarray(getattr(las, f)) for f in names}


def guess_intensity_range(max_value: float) -> float:
    """The sensor's full intensity scale: the smallest of 1, 255, 65535 that holds ``max_value`` (else the max)."""
    return next((s for s in INTENSITY_SCALES if max_value <= s), float(max_value))


@cache
def _guessed_range(root: Path, first: Path, middle: Path, last: Path) -> float:
    """Guess once per folder (and say so): the largest intensity of three scans spread over the recording."""
    top = max(float(read_scan(p)[:, 3].max(initial=0.0)) for p in {first, middle, last})
    scale = guess_intensity_range(top)
    print(f"{root}: intensity range guessed 0-{scale:g} (max {top:g} in the first, middle and last scans); "
          f"set intensity_range to override", file=sys.stderr)
    return scale


# ---------------------------------------------------------------------------------------------- poses
def read_poses_file(path: str | Path, num_scans: int) -> np.ndarray:
    """(F, 4, 4) LiDAR poses from KITTI 3x4 rows or TUM rows (told apart by the column count), F = num_scans."""
    path = Path(path)
    if not path.exists():
        raise DataError(path, "poses file not found")
    rows = [line.split() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    widths = sorted({len(r) for r in rows})
    if widths == [12]:
        poses = semantickitti.read_poses(path)
    elif widths == [8]:
        poses = _tum_poses(path, rows)
    else:
        raise DataError(path, f"rows of {widths} numbers: expected KITTI rows (12) or TUM rows (8) throughout")
    if len(poses) != num_scans:
        raise DataError(path, f"has {len(poses)} poses for {num_scans} scans (one pose per scan, in scan order)")
    return poses


def _tum_poses(path: Path, rows: list[list[str]]) -> np.ndarray:
    """TUM ``t x y z qx qy qz qw`` rows as 4x4 matrices (the timestamps are not needed: one row per scan)."""
    from scipy.spatial.transform import Rotation

    try:
        values = np.array(rows, dtype=np.float64)
    except ValueError:
        raise DataError(path, "TUM rows must be numbers") from None
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(values[:, 4:8]).as_matrix()
    poses[:, :3, 3] = values[:, 1:4]
    return poses


# ---------------------------------------------------------------------------------------------- the sequence
class Sequence:
    """A scan folder read as one sequence, with the interface of ``semantickitti.Sequence`` that the stages use."""

    def __init__(self, root: str | Path, seq: str | None = None, intensity_range: float | None = None):
        self.root = self.dir = Path(root)
        self.files = scan_files(self.root)
        self.seq = sequence_name(self.root)
        if seq is not None and seq != self.seq:
            raise DataError(self.root, f"sequence {seq!r} not found (a scan folder is the one sequence {self.seq!r})")
        self.frames: list[str] = [p.stem for p in self.files]
        if len(set(self.frames)) != len(self.frames):
            dup = next(f for f in self.frames if self.frames.count(f) > 1)
            raise DataError(self.root / dup, "two scan files share this name (LAS and LAZ of one scan?)")
        self._range = intensity_range

    @property
    def num_scans(self) -> int:
        return len(self.files)

    @property
    def poses_path(self) -> Path:
        """Where the poses are read from, and where ``pc2d poses`` writes them."""
        return self.root / POSES_FILE

    @cached_property
    def intensity_range(self) -> float:
        """The full intensity scale the scans are divided by: given, or guessed from the data."""
        if self._range is not None:
            if self._range <= 0:
                raise DataError(self.root, f"intensity_range must be > 0, got {self._range}")
            return float(self._range)
        f = self.files
        return _guessed_range(self.root.resolve(), f[0], f[len(f) // 2], f[-1])

    def scan_path(self, i: int) -> Path:
        return self.files[i]

    has_labels = False  # a scan folder is an unlabelled target, whatever else the folder holds

    def label_path(self, i: int) -> Path:
        """Where ground-truth labels would be (a scan folder has none: the target is unlabelled)."""
        return self.root / "labels" / f"{self.frames[i]}.label"

    def points(self, i: int) -> np.ndarray:
        """Scan ``i`` as (N, 4) float32, intensity divided by ``intensity_range``."""
        return self.points_and_times(i)[0]

    def points_and_times(self, i: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Scan ``i`` as ``points`` gives it, and its per-point timestamps (None without a time field)."""
        points, times = read_scan_times(self.files[i])
        points[:, 3] /= np.float32(self.intensity_range)
        return points, times

    def num_points(self, i: int) -> int:
        """Points of scan ``i``: from the file size for a KITTI ``.bin``, else by reading the scan."""
        path = self.files[i]
        if path.suffix == ".bin":
            from pc2d.datasets.semantickitti import record_count

            return record_count(path, 16, "4 float32")
        return len(read_scan_times(path)[0])

    def labels(self, i: int, num_points: int | None = None) -> None:
        """No ground truth in a scan folder."""
        return None

    @cached_property
    def lidar_poses(self) -> np.ndarray:
        """(F, 4, 4) LiDAR poses from ``poses.txt`` (KITTI or TUM rows), exactly one per scan."""
        return read_poses_file(self.poses_path, self.num_scans)

    def prediction_path(self, i: int, pred_root: str | Path) -> Path:
        return semantickitti.prediction_path(pred_root, self.seq, self.frames[i])


# ---------------------------------------------------------------------------------------------- writing
def write_scan(path: str | Path, points: np.ndarray, labels: np.ndarray | None = None, text: bool = False) -> Path:
    """Write (N, 4) x, y, z, intensity (and per-point labels) in the type of ``path``'s suffix (``text``: ASCII
    PCD / PLY, else binary); for tests, conversions and the docs' examples.

    LAS stores coordinates as integers of 0.1 mm and intensity as uint16 (the values are rounded); labels go to
    ``classification`` in LAS, a uint32 ``label`` field in PLY/PCD and ``<stem>.label`` beside a ``.bin``.
    """
    path = Path(path)
    points = np.asarray(points, dtype=np.float32)
    writer = {".bin": _write_bin, ".pcd": _write_pcd, ".ply": _write_ply, ".las": _write_las}[_kind(path)]
    writer(path, points, None if labels is None else np.asarray(labels).astype(np.uint32), text)
    return path


def _write_bin(path: Path, points: np.ndarray, labels: np.ndarray | None, text: bool) -> None:
    semantickitti.write_points(path, points)
    if labels is not None:
        semantickitti.write_labels(path.with_suffix(".label"), labels)


def _write_pcd(path: Path, points: np.ndarray, labels: np.ndarray | None, text: bool) -> None:
    from pypcd4 import Encoding, PointCloud

    cols, fields, types = [points[:, j] for j in range(4)], ["x", "y", "z", "intensity"], [np.float32] * 4
    if labels is not None:
        cols, fields, types = [*cols, labels], [*fields, LABEL_FIELD], [*types, np.uint32]
    encoding = Encoding.ASCII if text else Encoding.BINARY
    with atomic_path(path) as tmp:
        PointCloud.from_points(cols, fields, types).save(tmp, encoding=encoding)


def _write_ply(path: Path, points: np.ndarray, labels: np.ndarray | None, text: bool) -> None:
    from plyfile import PlyData, PlyElement

    dtype = [(c, "f4") for c in ("x", "y", "z", "intensity")] + ([(LABEL_FIELD, "u4")] if labels is not None else [])
    vertex = np.empty(len(points), dtype=dtype)
    for j, c in enumerate(("x", "y", "z", "intensity")):
        vertex[c] = points[:, j]
    if labels is not None:
        vertex[LABEL_FIELD] = labels
    with atomic_path(path) as tmp:
        PlyData([PlyElement.describe(vertex, "vertex")], text=text).write(str(tmp))


def _write_las(path: Path, points: np.ndarray, labels: np.ndarray | None, text: bool) -> None:
    import laspy

    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([1e-4, 1e-4, 1e-4])
    header.offsets = np.floor(points[:, :3].min(axis=0)) if len(points) else np.zeros(3)
    las = laspy.LasData(header)
    las.x, las.y, las.z = (points[:, j].astype(np.float64) for j in range(3))
    las.intensity = np.clip(np.round(points[:, 3]), 0, 65535).astype(np.uint16)
    if labels is not None:
        las.classification = _classification(path, labels)
    _save_las(las, path)


def _save_las(las, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Write atomically; LAZ (compressed through lazrs) when the name ends in .laz."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        las.write(f, do_compress=path.suffix.lower() == ".laz")


def _classification(path: Path, labels: np.ndarray) -> np.ndarray:
    """LAS classification is one byte (point formats 6-10; 5 bits in 0-5): refuse ids that do not fit."""
    if labels.size and labels.max() > 255:
        raise DataError(path, f"label {int(labels.max())} does not fit LAS classification (0-255)")
    return labels.astype(np.uint8)


def write_labelled(scan: str | Path, labels: np.ndarray, out_dir: str | Path) -> Path:
    """The user's scan file with per-point labels added, under ``out_dir`` (same name and type).

    LAS/LAZ keep every original field and get ``classification``; PLY keeps its vertex fields and gets a
    ``label`` column; PCD keeps its fields plus ``label``; ``.bin`` scans get ``<stem>.label`` (uint32) only.
    """
    scan, out_dir = Path(scan), Path(out_dir)
    labels = np.asarray(labels).astype(np.uint32)
    kind = _kind(scan)
    if kind == ".bin":
        path = out_dir / f"{scan.stem}.label"
        semantickitti.write_labels(path, labels)
        return path
    path = out_dir / scan.name
    {".pcd": _label_pcd, ".ply": _label_ply, ".las": _label_las}[kind](scan, labels, path)
    return path


def _check_count(scan: Path, n: int, labels: np.ndarray) -> None:
    if n != len(labels):
        raise DataError(scan, f"has {n} points but {len(labels)} labels were predicted")


def _label_pcd(scan: Path, labels: np.ndarray, out: Path) -> None:
    from pypcd4 import Encoding, PointCloud

    pc = PointCloud.from_path(scan)  # keeps the file's encoding (ASCII, binary or binary_compressed)
    _check_count(scan, pc.points, labels)
    fields = [f for f in pc.fields if f != LABEL_FIELD]
    cols = [pc.pc_data[f] for f in fields] + [labels]
    types = [pc.pc_data.dtype[f].type for f in fields] + [np.uint32]
    with atomic_path(out) as tmp:
        PointCloud.from_points(cols, [*fields, LABEL_FIELD], types).save(tmp, encoding=Encoding(pc.metadata.data))


def _label_ply(scan: Path, labels: np.ndarray, out: Path) -> None:
    from plyfile import PlyData, PlyElement

    ply = PlyData.read(str(scan))
    vertex = ply["vertex"].data
    _check_count(scan, len(vertex), labels)
    keep = [n for n in vertex.dtype.names if n != LABEL_FIELD]
    data = np.empty(len(vertex), dtype=[(n, vertex.dtype[n]) for n in keep] + [(LABEL_FIELD, "u4")])
    for n in keep:
        data[n] = vertex[n]
    data[LABEL_FIELD] = labels
    elements = [PlyElement.describe(data, "vertex") if e.name == "vertex" else e for e in ply.elements]
    with atomic_path(out) as tmp:
        PlyData(elements, text=ply.text, byte_order=ply.byte_order).write(str(tmp))


def _label_las(scan: Path, labels: np.ndarray, out: Path) -> None:
    import laspy

    las = laspy.read(scan)
    _check_count(scan, len(las.points), labels)
    las.classification = _classification(scan, labels)
    _save_las(las, out)


def write_legend(out_dir: str | Path, taxonomy: str) -> Path:
    """``classes.txt``: the id -> class name table of the written labels."""
    from pc2d.taxonomy import get_system

    classes = get_system(taxonomy).classes
    return write_text(Path(out_dir) / "classes.txt", "".join(f"{k} {n}\n" for k, n in enumerate(classes)))
