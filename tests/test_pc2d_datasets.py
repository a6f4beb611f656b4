"""PC2D datasets: views see the scene, determinism, label mapping, export round trip, resume, CLI, preview."""

from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from pc2d.cli import app
from pc2d.config import load_config
from pc2d.errors import ConfigError
from pc2d.pc2d_datasets import ExportedPC2D, PC2DConfig, PC2DDataset, generate, preview_mosaic
from pc2d.views.placement import FAMILIES
from toy_scene import write_toy_scene


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    """Two coarse toy streets (45k points each), one SemanticKITTI-like (heading x), one nuScenes-like (y)."""
    root = tmp_path_factory.mktemp("scenes")
    write_toy_scene(root, "street_x", spacing=0.2)
    write_toy_scene(root, "street_y", spacing=0.2, heading="y", seed=1)
    return root


@pytest.fixture(scope="module")
def dense(tmp_path_factory) -> Path:
    """The toy streets at 10 cm spacing (180k points), dense enough to look solid at 96x48."""
    root = tmp_path_factory.mktemp("dense")
    write_toy_scene(root, "street_x", spacing=0.1)
    write_toy_scene(root, "street_y", spacing=0.1, heading="y", seed=1)
    return root


def tiny(**overrides) -> PC2DConfig:
    return load_config(PC2DConfig, ["tiny", overrides], group="pc2d")


def test_every_family_sees_mostly_scene_points(dense: Path) -> None:
    cfg = tiny(views={"width": 96, "height": 48, "counts": {f: 3 for f in FAMILIES}})
    for name in ("street_x", "street_y"):
        ds = PC2DDataset([dense / name], "intensity", "common10", cfg)
        assert len(ds) == 12
        cover = {f: [] for f in FAMILIES}
        for i in range(len(ds)):
            item = ds[i]
            cover[item["family"]].append(float((item["image"].amax(0) > 0).float().mean()))
        assert all(min(c) > 0.4 for c in cover.values()), cover
        assert np.mean(cover["top"] + cover["bottom"] + cover["conic"]) > 0.8, cover


def test_items_are_deterministic_and_labels_are_mapped(scenes: Path) -> None:
    dirs = [scenes / "street_x", scenes / "street_y"]
    a, b = (PC2DDataset(dirs, "normals", "common10", tiny(), seed=3) for _ in range(2))
    other = PC2DDataset(dirs, "normals", "common10", tiny(), seed=4)
    assert len(a) == 12 and [a[i]["scene"] for i in (0, 5, 6, 11)] == ["street_x"] * 2 + ["street_y"] * 2
    assert [a[i]["family"] for i in range(6)] == ["car", "car", "conic", "conic", "top", "bottom"]
    for i in (0, 7):
        x, y = a[i], b[i]
        assert torch.equal(x["image"], y["image"]) and torch.equal(x["label"], y["label"])
    assert not torch.equal(a[0]["image"], other[0]["image"])
    item = a[4]  # a top view of the street: road, sidewalk, terrain, car (SemanticKITTI raw -> common10)
    assert item["image"].shape == (3, 32, 64) and item["label"].shape == (32, 64)
    assert item["label"].dtype == torch.int64 and item["image"].dtype == torch.float32
    assert set(item["label"].unique().tolist()) <= {0, 1, 7, 8, 9}
    assert {7, 8, 9} <= set(item["label"].unique().tolist())


def test_random_length_mode_and_val_split(scenes: Path) -> None:
    dirs = [scenes / "street_x", scenes / "street_y"]
    ds = PC2DDataset(dirs, "depth", "common10", tiny(length=40))
    assert len(ds) == 40
    specs = [ds.view(i) for i in range(40)]
    assert {s.scene for s in specs} == {0, 1} and {s.family for s in specs} == set(FAMILIES)
    val = PC2DDataset(dirs, "depth", "common10", tiny(), split="val")
    assert len(val) == 8 and not np.array_equal(val.view(0).camera.world_to_cam,
                                                 PC2DDataset(dirs, "depth", "common10", tiny()).view(0).camera.world_to_cam)
    with pytest.raises(IndexError):
        ds.view(40)


def test_object_views_aim_at_things_in_random_training_samples_only(dense: Path) -> None:
    dirs = [dense / "street_x", dense / "street_y"]
    plain = PC2DDataset(dirs, "depth", "common10", tiny(length=40))
    ds = PC2DDataset(dirs, "depth", "common10", tiny(length=40, objects={"share": 0.5}))
    families = [ds.view(i).family for i in range(40)]
    assert 10 <= families.count("object") <= 30
    # the object views look at the toy street's car box: car (common10 id 1) covers the image centre
    centres = [ds[i]["label"][14:18, 30:34] for i in range(40) if families[i] == "object"]
    assert np.mean([(c == 1).float().mean().item() for c in centres]) > 0.9
    # off by default, and never in validation or fixed-count views: those stay the anchored families' views
    assert "object" not in [plain.view(i).family for i in range(40)]
    for split in ("val", "train"):  # the tiny preset enumerates its counts (length 0)
        fixed = PC2DDataset(dirs, "depth", "common10", tiny(objects={"share": 1.0}), split=split)
        reference = PC2DDataset(dirs, "depth", "common10", tiny(), split=split)
        assert [fixed.view(i).family for i in range(len(fixed))] == [reference.view(i).family for i in range(len(reference))]
    with pytest.raises(ConfigError, match="objects.share"):
        tiny(objects={"share": 1.5})


def test_exported_dataset_reads_back_the_same_tensors(scenes: Path, tmp_path: Path) -> None:
    dirs = [scenes / "street_x", scenes / "street_y"]
    cfg = tiny(render={"empty_label": "ignore", "label_point_size": 3})
    manifest = generate(dirs, tmp_path, "normals", "common10", cfg, "train", seed=2, progress=False)
    live, exported = PC2DDataset(dirs, "normals", "common10", cfg, seed=2), ExportedPC2D(tmp_path, "train")
    assert len(exported) == len(live) == len(manifest.read_text().splitlines()) == 12
    for i in range(len(live)):
        x, y = live[i], exported[i]
        assert torch.equal(x["image"], y["image"]) and torch.equal(x["label"], y["label"])
        assert (x["scene"], x["family"]) == (y["scene"], y["family"])
    assert (exported[0]["label"] == 255).any()
    e = exported.entries[3]
    assert e["modality"] == "normals" and len(e["K"]) == 3 and len(e["world_to_cam"]) == 4
    assert exported.info["empty_value"] == 255 and exported.info["classes"][1] == "car"


def test_generate_cli_resumes_and_previews(scenes: Path, tmp_path: Path) -> None:
    run = CliRunner().invoke
    out = tmp_path / "pc2d"
    args = ["generate", "--scenes", str(scenes), "--out", str(out), "--preset", "tiny", "--modality", "depth",
            "--quiet", "views.width=32", "views.height=16"]
    assert run(app, args + ["--preview"]).exit_code == 0
    assert (out / "preview.png").exists() and len(list((out / "val" / "labels").glob("*.png"))) == 8
    first = out / "train" / "images" / "0000000.png"
    first.unlink()
    stamp = (out / "train" / "images" / "0000001.png").stat().st_mtime_ns
    assert run(app, args).exit_code == 0
    assert first.exists() and (out / "train" / "images" / "0000001.png").stat().st_mtime_ns == stamp
    bad = run(app, args[:-1] + ["views.height=20"])
    assert bad.exit_code != 0 and "other settings" in str(bad.exception)


def test_preview_mosaic_shape(scenes: Path) -> None:
    cfg = tiny()
    m = preview_mosaic([scenes / "street_x"], ["intensity", "depth"], "common10", cfg, per_family=1, tile_width=64)
    assert m.dtype == np.uint8 and m.shape == (4 * (32 + 4), 3 * (64 + 4), 3)
    objects = preview_mosaic([scenes / "street_x"], ["depth"], "common10", tiny(length=8, objects={"share": 0.5}),
                             per_family=2, tile_width=64)
    assert objects.shape == (10 * (32 + 4), 2 * (64 + 4), 3)  # two rows of object views after the eight


def test_voxel_downsampling_keeps_points_and_labels_aligned(scenes: Path) -> None:
    full = PC2DDataset([scenes / "street_x"], "intensity", "common10", tiny()).scene_tensors(0)
    vox = PC2DDataset([scenes / "street_x"], "intensity", "common10", tiny(voxel_size=0.5)).scene_tensors(0)
    assert len(full.points) == 46080 and 0 < len(vox.points) < len(full.points) // 4
    assert len(vox.features) == len(vox.labels) == len(vox.points)
    # every kept point is an original point with its own label (a car point is still a car)
    car = vox.points[vox.labels == 1]
    assert len(car) > 0 and ((car[:, 0] >= 7.9) & (car[:, 0] <= 12.1)).all()


def test_label_point_size_is_separate_from_the_image_one(scenes: Path) -> None:
    cfg = tiny(render={"image_point_size": 1, "label_point_size": 3, "empty_label": "ignore"})
    ds = PC2DDataset([scenes / "street_x"], "intensity", "common10", cfg)
    item = ds[4]  # top view
    filled_image = int((item["image"].amax(0) > 0).sum())
    filled_label = int((item["label"] != 255).sum())
    assert filled_label > filled_image > 0


@pytest.mark.parametrize("modality", ["intensity", "normals"])
def test_culled_views_equal_whole_scene_views(dense: Path, modality: str) -> None:
    """Training views rendered from the cells a view's frustum meets are the whole scene's renders, bit for bit."""
    culled = PC2DDataset([dense / "street_x"], modality, "common10", tiny(cull_cell=1.0))
    whole = PC2DDataset([dense / "street_x"], modality, "common10", tiny(cull_cell=0.0))
    assert culled.scene_tensors(0).cells is not None and whole.scene_tensors(0).cells is None
    for i in range(len(culled)):
        a, b = culled[i], whole[i]
        assert torch.equal(a["image"], b["image"]) and torch.equal(a["label"], b["label"]), i
