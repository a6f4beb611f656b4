"""`prepare` on the synthetic world's tiny datasets (fixtures ``sk_tiny``, ``ns_tiny``, ``sl_tiny``)."""

from pathlib import Path

import numpy as np
import pytest
from pykdtree.kdtree import KDTree

from pc2d.config import load_config
from pc2d.datasets.semantickitti import Sequence, read_image_labels
from pc2d.errors import DataError
from pc2d.scenes.colour import CameraView, project_visible
from pc2d.scenes.config import PrepareConfig
from pc2d.scenes.prepare import prepare_dataset
from pc2d.scenes.scene import Scene

MOVING_SK = [252, 253, 254, 255, 256, 257, 258, 259]


def prepare(dataset: str, root: Path, out: Path, *overrides: str) -> list[Path]:
    cfg = load_config(PrepareConfig, ["tiny", {"dataset": dataset, "root": str(root), "out": str(out)}],
                      list(overrides), group="scenes")
    return prepare_dataset(cfg, progress=False)


def static_registration_error(s: Scene, moving: list[int]) -> float:
    """Median distance from the last scan's static points to the first scan's (the scene is registered)."""
    si, lab, pts = np.asarray(s.scan_index), np.asarray(s.labels), np.asarray(s.points)
    static = ~np.isin(lab, moving)
    first, last = pts[(si == 0) & static], pts[(si == si.max()) & static]
    d, _ = KDTree(first).query(last, k=1)
    return float(np.median(d))


def assert_normals_face_their_sensor(s: Scene) -> None:
    n = np.asarray(s.normals)
    assert (np.einsum("ij,ij->i", n, s.sensor_origins() - np.asarray(s.points)) >= 0).all()


def test_semantickitti_world_scenes(sk_tiny: Path, tmp_path: Path) -> None:
    paths = prepare("semantickitti", sk_tiny, tmp_path / "out", "colourise=true")
    seq = Sequence(sk_tiny, "00")
    assert [p.name for p in paths][0] == "00_000000_000003" and len(paths) == seq.num_scans // 4
    s = Scene.load(paths[1])
    assert static_registration_error(s, MOVING_SK) < 0.15
    assert_normals_face_their_sensor(s)
    assert int(np.asarray(s.scan_sizes).sum()) == s.meta["counts"]["original_points"]
    # the camera chain (P2, Tr, poses) is right: the points a camera sees carry the labels of its mask
    start = s.meta["frames"][0]
    j = start + 1
    mask = read_image_labels(seq.image_label_path(j))
    view = CameraView(mask, seq.calib["Tr"] @ np.linalg.inv(seq.lidar_poses[j]) @ seq.lidar_poses[start],
                      seq.calib["P2"][:3])
    idx, u, v = project_visible(np.asarray(s.points), view, 0.5, 50.0, 3)
    assert len(idx) > 1000 and (mask[v, u] == np.asarray(s.labels)[idx]).mean() > 0.85
    rgb = np.asarray(s.rgb)
    assert (rgb.max(axis=1) != rgb.min(axis=1)).mean() > 0.05  # some points took a camera colour


def test_nuscenes_world_scene(ns_tiny: Path, tmp_path: Path) -> None:
    (path,) = prepare("nuscenes", ns_tiny, tmp_path / "out")
    s = Scene.load(path)
    key = np.asarray(s.meta["key_frame"])
    src = np.asarray(s.label_source)
    annotated = key[np.asarray(s.scan_index)]
    assert key.sum() >= 2 and (src[annotated] == 1).all() and (src[~annotated] == 2).all()
    assert set(np.unique(np.asarray(s.labels)[~annotated])) <= set(np.unique(np.asarray(s.labels)[annotated]))
    # tiny preset: 32 beams, 1 deg azimuth steps, so points lie ~0.2 m apart at 10 m (vehicles 14-23 excluded)
    assert static_registration_error(s, list(range(14, 24))) < 0.3
    assert_normals_face_their_sensor(s)


def test_nuscenes_world_colours_from_six_cameras_cam_front_first(ns_tiny: Path, ns_six: Path,
                                                                 tmp_path: Path) -> None:
    def colours(root: Path, name: str, *overrides: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rgb, whether a camera coloured the point (else grey intensity), points in the scene frame."""
        (path,) = prepare("nuscenes", root, tmp_path / name, "colourise=true", "normals=false", *overrides)
        s = Scene.load(path)
        rgb, grey = np.asarray(s.rgb), np.clip(np.asarray(s.intensity) * 255, 0, 255).astype(np.uint8)
        return rgb, (rgb != grey[:, None]).any(axis=1), np.asarray(s.points)

    six, seen_six, points = colours(ns_six, "six")
    front, seen_front, _ = colours(ns_six, "front", "colour_cameras=[CAM_FRONT]")
    behind = points[:, 1] < -3  # the scene frame is the first sweep's LIDAR_TOP (y forward); the ego drives on
    beside = (np.abs(points[:, 0]) > 3) & (np.abs(points[:, 1]) < 1)
    assert behind.sum() > 1000 and not seen_front[behind].any() and seen_six[behind].mean() > 0.6  # 0.78
    assert beside.sum() > 1000 and seen_front[beside].mean() < 0.05 and seen_six[beside].mean() > 0.9  # 0, 0.99
    # where CAM_FRONT sees a point it gives the colour, whatever the other cameras see
    assert seen_six[seen_front].all() and np.array_equal(six[seen_front], front[seen_front])
    # a dataset with CAM_FRONT alone colourises from it alone under the default six-camera setting, as before
    assert np.array_equal(colours(ns_tiny, "tiny")[0], front)
    with pytest.raises(DataError, match="no images of CAM_BACK"):
        colours(ns_tiny, "none", "colour_cameras=[CAM_BACK]")


def test_synlidar_world_scenes(sl_tiny: Path, tmp_path: Path) -> None:
    paths = prepare("synlidar", sl_tiny, tmp_path / "out")
    s = Scene.load(paths[0])
    assert "calib" not in s.meta and s.meta["equalisation"]["passes"] == "per-scan+scene"
    assert static_registration_error(s, [1, 2, 3, 4, 5, 6, 7, 12, 13, 14, 15, 16, 17]) < 0.15


def test_knn_propagation_recovers_a_held_out_key_frame(ns_tiny: Path, tmp_path: Path) -> None:
    from pc2d.datasets.nuscenes import NuScenesReader
    from pc2d.scenes.prepare import nuscenes_scene

    reader = NuScenesReader(ns_tiny)
    name = reader.scene_names()[0]
    keys = [i for i, s in enumerate(reader.sweeps(name)) if s.is_key_frame]
    held = reader.sweeps(name)[keys[1]]

    class Hiding:  # the reader, with the middle key frame's labels hidden
        def __getattr__(self, attr: str) -> object:
            return getattr(reader, attr)

        def labels(self, sweep: object) -> np.ndarray | None:
            return None if sweep.token == held.token else reader.labels(sweep)

    cfg = PrepareConfig(dataset="nuscenes", root=str(ns_tiny), out=str(tmp_path), normals=False)
    arrays, _ = nuscenes_scene(cfg, Hiding(), name)
    sel = arrays["scan_index"] == keys[1]
    assert (arrays["label_source"][sel] == 2).all()
    truth = reader.labels(held)[arrays["point_index"][sel]]
    assert (arrays["labels"][sel] == truth).mean() > 0.9  # 0.977 with the tiny preset (seed 0)
