"""Mapillary Vistas v1.2 reader and its mappings (the authors' converters) on a tiny fake folder."""

import json

import numpy as np
import pytest
from PIL import Image

from pc2d.errors import DataError
from pc2d.datasets import mapillary
from pc2d.rare.camera_data import camera_dataset
from pc2d.rare.config import CameraDataConfig


def test_rare_mapping_rows() -> None:
    lut = mapillary.mapping("rare")
    assert lut.shape == (66,)
    assert lut[[49, 50]].tolist() == [1, 1]  # Traffic Sign (Back), (Front)
    assert lut[[8, 23, 24]].tolist() == [2, 2, 2]  # Crosswalk - Plain, Lane Marking - Crosswalk / General
    assert np.flatnonzero(lut).tolist() == [8, 23, 24, 49, 50]
    assert lut[46] == 0 and lut[48] == 0  # sign frame and traffic light stay background


def test_uda_and_ext_mapping_rows() -> None:
    uda, ext = mapillary.mapping("uda"), mapillary.mapping("ext")
    assert [uda[i] for i in (2, 13, 19, 20, 27, 30, 54, 55, 61, 65)] == [8, 7, 6, 2, 0, 10, 5, 1, 4, 0]
    assert [ext[i] for i in (8, 19, 27, 46, 47, 49, 50, 52, 54, 55)] == [7, 0, 6, 13, 13, 8, 8, 0, 0, 14]
    assert mapillary.NAMES[49] == "Traffic Sign (Back)" and mapillary.NAMES[65] == "Unlabeled"
    with pytest.raises(DataError, match="no Mapillary mapping"):
        mapillary.mapping("sk19")


def _colour(i: int) -> list[int]:
    return [i, 255 - i, (7 * i) % 256]


def _fake_vistas(root, labels: np.ndarray, rgb_labels: bool = False) -> None:
    config = {"labels": [{"readable": n, "name": n.lower(), "color": _colour(i), "instances": False}
                         for i, n in enumerate(mapillary.NAMES)]}
    (root / "config_v1.2.json").write_text(json.dumps(config))
    (root / "training" / "images").mkdir(parents=True)
    (root / "training" / "v1.2" / "labels").mkdir(parents=True)
    Image.fromarray(np.full(labels.shape + (3,), 128, np.uint8)).save(root / "training" / "images" / "k1.jpg")
    if rgb_labels:
        im = Image.fromarray(np.array([_colour(int(i)) for i in labels.ravel()], np.uint8).reshape(labels.shape + (3,)))
    else:
        im = Image.fromarray(labels.astype(np.uint8), mode="L").convert("P")
        im.putpalette([c for i in range(256) for c in _colour(min(i, 65))])
    im.save(root / "training" / "v1.2" / "labels" / "k1.png")


@pytest.mark.parametrize("rgb_labels", [False, True])
def test_fake_folder_reads_into_rare_ids(tmp_path, rgb_labels: bool) -> None:
    labels = np.array([[49, 50, 8, 23], [24, 13, 65, 0]])
    _fake_vistas(tmp_path, labels, rgb_labels)
    cfg = CameraDataConfig(format="mapillary", root=str(tmp_path), height=2, width=4)
    item = camera_dataset(cfg, "rare", train=False)[0]
    assert item["label"].tolist() == [[1, 1, 2, 2], [2, 0, 0, 0]]
    assert item["image"].shape == (3, 2, 4) and abs(float(item["image"].mean()) - 128 / 255) < 0.02


def test_wrong_config_and_missing_label_are_clear(tmp_path) -> None:
    _fake_vistas(tmp_path, np.zeros((2, 4), int))
    (tmp_path / "training" / "v1.2" / "labels" / "k1.png").unlink()
    with pytest.raises(DataError, match="label PNG missing"):
        mapillary.samples(tmp_path)
    (tmp_path / "config_v1.2.json").write_text(json.dumps({"labels": [{"readable": "Bird"}]}))
    with pytest.raises(DataError, match="has 1 labels; v1.2 has 66"):
        mapillary.read_config(tmp_path)
