"""Values a library would choke on are refused by the config, naming the key, before anything is read or written."""

from __future__ import annotations

from pathlib import Path

import pytest
from faultkit import assert_refused, prepare_args, run_pc2d


@pytest.mark.parametrize("override, key", [
    ("box_far=[[-50,50]]", "box_far"),
    ("box_far=[[-50,50],[-50,50],[3,-3]]", "box_far"),
    ("normals_knn=0", "normals_knn"),
    ("scans_per_scene=0", "scans_per_scene"),
    ("radius_close=-1", "radius_close"),
    ("colour_cameras=[CAM_TOP]", "colour_cameras"),
    ("no_such_key=1", "no_such_key"),
])
def test_prepare_config(sk_tiny: Path, tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "out"
    assert_refused(run_pc2d(*prepare_args(sk_tiny, out, override)), key)
    assert not out.exists()


@pytest.mark.parametrize("override, key", [("views.width=0", "views.width"), ("views.height=-4", "views.height")])
def test_generate_view_size(sk_scenes: Path, tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "pc2d"
    assert_refused(run_pc2d("generate", "--scenes", sk_scenes, "--out", out, "--quiet", override), key)
    assert not out.exists()


@pytest.mark.parametrize("override, key", [("lr=-1", "lr"), ("iterations=-3", "iterations"),
                                           ("batch_size=0", "batch_size"),
                                           ("checkpoint_every=0", "checkpoint_every")])
def test_train_3d_values(sk_tiny: Path, tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "run"
    assert_refused(run_pc2d("train-3d", "--dataset", "semantickitti", "--root", sk_tiny, "--out", out,
                            "--preset", "tiny", override), key)
    assert not out.exists()


def test_yaml_syntax_error_names_the_file(sk_tiny: Path, tmp_path: Path) -> None:
    preset = tmp_path / "broken.yaml"
    preset.write_text("scans_per_scene: [4\nnormals_knn: 10\n")
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out", "--preset", preset)), "broken.yaml")


def test_yaml_that_is_not_a_mapping(sk_tiny: Path, tmp_path: Path) -> None:
    preset = tmp_path / "list.yaml"
    preset.write_text("- 1\n- 2\n")
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out", "--preset", preset)), "list.yaml", "mapping")


def test_unknown_preset_lists_the_known_ones(sk_tiny: Path, tmp_path: Path) -> None:
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out", "--preset", "tinny")), "tinny", "tiny")


@pytest.mark.parametrize("override, key", [("placement.width=0", "fusion.placement.width"),
                                           ("placement.bogus=1", "bogus"), ("smooth_k=-1", "fusion.smooth_k"),
                                           ("mesh_voxel=0", "fusion.mesh_voxel")])
def test_pseudo_label_values(sk_scenes: Path, tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "pseudo"
    assert_refused(run_pc2d("pseudo-label", "--scenes", sk_scenes, "--ensemble", tmp_path / "e.yaml", "--out", out,
                            "--preset", "tiny", "--quiet", override), key)
    assert not out.exists()


@pytest.mark.parametrize("override, key", [("optim.lr=-1", "optim.lr"), ("iterations=-1", "iterations")])
def test_train_2d_values(sk_scenes: Path, tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "models2d"
    assert_refused(run_pc2d("train-2d", "--out", out, "--scenes", sk_scenes, "--modality", "intensity",
                            "--preset", "tiny", override), key)
    assert not out.exists()
