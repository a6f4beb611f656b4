"""Camera images + masks of a SemanticKITTI-format dataset as a torch Dataset in a target taxonomy."""

import numpy as np
import pytest
import torch
from PIL import Image

from pc2d.datasets.semantickitti import write_image_labels
from pc2d.errors import ConfigError, DataError
from pc2d.datasets.semantickitti import camera_masks as semantickitti_samples
from pc2d.rare.camera_data import CameraSegDataset, camera_dataset
from pc2d.rare.config import CameraDataConfig


def _fake_kitti(root, masks: list[np.ndarray]) -> None:
    d = root / "sequences" / "00"
    (d / "image_2").mkdir(parents=True)
    for i, mask in enumerate(masks):
        rgb = np.zeros(mask.shape + (3,), np.uint8)
        rgb[..., 0] = np.arange(mask.shape[1], dtype=np.uint8)[None] * 10  # red ramp along x
        Image.fromarray(rgb).save(d / "image_2" / f"{i:06d}.png")
        write_image_labels(d / "image_2_labels" / f"{i:06d}.png", mask)
    Image.fromarray(np.zeros((4, 8, 3), np.uint8)).save(d / "image_2" / "000099.png")  # no mask: skipped


MASK = np.array([[81, 81, 60, 40, 0, 0, 10, 81],
                 [81, 81, 60, 40, 0, 0, 10, 81],
                 [50, 50, 60, 40, 0, 0, 10, 72],
                 [50, 50, 60, 40, 0, 0, 10, 72]])


def test_kitti_masks_map_into_rare(tmp_path) -> None:
    _fake_kitti(tmp_path, [MASK])
    assert [p[0].name for p in semantickitti_samples(tmp_path)] == ["000000.png"]
    cfg = CameraDataConfig(format="semantickitti", root=str(tmp_path), height=4, width=8)
    item = camera_dataset(cfg, "rare", train=False)[0]
    assert item["label"].dtype == torch.int64
    assert item["label"][0].tolist() == [1, 1, 2, 0, 0, 0, 0, 1]  # 81 traffic-sign, 60 lane-marking
    assert item["label"][3].tolist() == [0, 0, 2, 0, 0, 0, 0, 0]
    assert item["image"].shape == (3, 4, 8) and item["image"].dtype == torch.float32
    assert torch.allclose(item["image"][0, 0], torch.arange(8) * 10 / 255.0)


def test_training_items_crop_and_flip_consistently(tmp_path) -> None:
    _fake_kitti(tmp_path, [MASK])
    cfg = CameraDataConfig(format="semantickitti", root=str(tmp_path), height=4, width=4, scale_min=1.0,
                           scale_max=1.0, repeats=50)
    ds = camera_dataset(cfg, "rare", train=True, seed=3)
    assert len(ds) == 50
    mapped = ds.lut[MASK]
    flips, starts = 0, set()
    for i in range(20):
        item = ds[i]
        assert torch.equal(item["image"], ds[i]["image"])  # deterministic by (seed, i)
        xs = torch.round(item["image"][0, 0] * 255 / 10).long().tolist()  # original x of each column
        flipped = xs[0] > xs[-1]
        expected = mapped[:, xs]  # the label went through the same crop and flip as the image
        assert xs == (list(range(xs[0], xs[0] - 4, -1)) if flipped else list(range(xs[0], xs[0] + 4)))
        assert item["label"].tolist() == expected.tolist()
        flips += flipped
        starts.add(min(xs))
    assert 0 < flips < 20 and len(starts) > 1


def test_focus_crops_hold_the_rare_class(tmp_path) -> None:
    mask = np.full((8, 32), 40)
    mask[1:3, 29:31] = 81  # one small sign near the right edge
    _fake_kitti(tmp_path, [mask])
    base = dict(format="semantickitti", root=str(tmp_path), height=4, width=8, scale_min=1.0, scale_max=1.0)
    focused = camera_dataset(CameraDataConfig(**base, focus_classes=["traffic_sign"], focus_prob=1.0), "rare")
    plain = camera_dataset(CameraDataConfig(**base, focus_prob=1.0), "rare")
    assert all((focused[i]["label"] == 1).any() for i in range(30))
    assert sum(bool((plain[i]["label"] == 1).any()) for i in range(30)) < 15
    with pytest.raises(ConfigError, match="not classes of 'rare'"):
        camera_dataset(CameraDataConfig(**base, focus_classes=["sign"]), "rare")


def test_unknown_raw_id_names_the_file(tmp_path) -> None:
    bad = MASK.copy()
    bad[0, 0] = 7  # not a SemanticKITTI id
    _fake_kitti(tmp_path, [bad])
    ds = camera_dataset(CameraDataConfig(format="semantickitti", root=str(tmp_path), height=4, width=8), "rare",
                        train=False)
    with pytest.raises(DataError, match=r"000000.png.*\[7\]"):
        ds[0]


def test_resize_covers_the_crop_with_nearest_labels(tmp_path) -> None:
    _fake_kitti(tmp_path, [MASK])
    samples = semantickitti_samples(tmp_path)
    lut = np.zeros(260, np.int64)
    lut[81] = 1
    ds = CameraSegDataset(samples, lambda p: np.asarray(Image.open(p)).astype(np.int64), lut,
                          CameraDataConfig(height=8, width=16), train=False)
    label = ds[0]["label"]
    assert label.shape == (8, 16)
    assert label[:4, :4].unique().tolist() == [1] and label[4:, :4].unique().tolist() == [0]
