"""Every native format through the one interface (pc2d.formats): groups, scans, points, labels, a prediction
written and read back; and no dataset-name branch outside pc2d.formats in the stages that use it."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import pc2d
from pc2d.formats import FORMATS, get_format


@pytest.fixture
def roots(sk_tiny: Path, ns_tiny: Path, sl_tiny: Path, tmp_path: Path) -> dict[str, Path]:
    """One dataset per format; the scan folder is SemanticKITTI's first sequence without its labels."""
    folder = tmp_path / "scans"
    shutil.copytree(sorted((sk_tiny / "sequences").iterdir())[0] / "velodyne", folder)
    return {"semantickitti": sk_tiny, "nuscenes": ns_tiny, "synlidar": sl_tiny, "folder": folder}


def test_every_format_reads_writes_and_reads_back_a_prediction(roots: dict[str, Path], tmp_path: Path) -> None:
    assert set(roots) == set(FORMATS)
    for name, root in roots.items():
        fmt = get_format(name)
        native = fmt.open(root)
        group = native.groups()[0]
        scans = native.scans(group)
        assert scans and all(s.group == group for s in scans), name
        scan = scans[-1]
        points = native.points(scan)
        assert points.shape == (native.num_points(scan), 4) and points.dtype == np.float32, name
        labels = native.labels(scan)
        assert (labels is not None) == fmt.labelled, name
        if labels is not None:
            assert len(labels) == len(points) and labels.max() > 0, name
        raw = np.arange(len(points)) % 20 + 1
        pred = tmp_path / "pred" / name
        path = fmt.write_prediction(pred, scan, raw, split="val")
        assert path == fmt.prediction_path(pred, scan, split="val") == fmt.find_prediction(pred)(scan), name
        assert np.array_equal(fmt.read_label_file(path, len(points)), raw), name
        assert fmt.tree_groups(native, pred, None) == [group], name
        side = fmt.side_array_path(pred, scan, "pseudo_confidence")
        assert side.suffix == ".npy" and scan.frame in side.name, name


def test_nuscenes_scans_are_key_frames_unless_all_sweeps(ns_tiny: Path) -> None:
    native = get_format("nuscenes").open(ns_tiny)
    group = native.groups()[0]
    keys, every = native.scans(group), native.scans(group, all_sweeps=True)
    assert all(s.key_frame for s in keys) and len(every) > len(keys)
    assert [s.index for s in every] == list(range(len(every)))


def test_camera_frames_where_the_format_has_them(sk_tiny: Path, sl_tiny: Path) -> None:
    from pc2d.errors import DataError

    pairs = get_format("semantickitti").camera_frames(sk_tiny)
    assert pairs and all(image.exists() and mask.exists() for image, mask in pairs)
    with pytest.raises(DataError, match="synlidar datasets have no camera masks"):
        get_format("synlidar").camera_frames(sl_tiny)


# the stages that read and write native data through pc2d.formats (scene preparation keeps one recipe per format)
USERS = ("models3d/data.py", "fusion/outputs.py", "datasets/evaluate.py", "datasets/splits.py", "report/experiment.py",
         "rare/camera_data.py")


def test_the_stages_that_use_the_interface_branch_on_no_dataset_name() -> None:
    names = "|".join(FORMATS)
    branch = re.compile(rf"""[=!]= ["'](?:{names})["']|\.nusc is (?:not )?None""")
    root = Path(pc2d.__file__).parent
    found = {f: branch.findall((root / f).read_text()) for f in USERS}
    assert not any(found.values()), found
