"""pc2d's own artifacts, broken: a truncated scene array, a corrupt meta.json, the wrong kind of file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from faultkit import assert_refused, copy, predict_args, run_pc2d, snapshot

SCENE = "00_000000_000003"


@pytest.fixture
def scenes(sk_scenes: Path, tmp_path: Path) -> Path:
    return copy(sk_scenes, tmp_path / "scenes")


def generate_args(scenes: Path, out: Path) -> list[object]:
    return ["generate", "--scenes", scenes, "--out", out, "--preset", "tiny", "--split", "train", "--quiet"]


def test_truncated_scene_array(scenes: Path, tmp_path: Path) -> None:
    path = scenes / SCENE / "points.npy"
    path.write_bytes(path.read_bytes()[:200])
    assert_refused(run_pc2d(*generate_args(scenes, tmp_path / "pc2d")), "points.npy", "prepare the scene again")
    assert not (tmp_path / "pc2d").exists()


def test_scene_array_with_the_wrong_length(scenes: Path, tmp_path: Path) -> None:
    path = scenes / SCENE / "intensity.npy"
    np.save(path, np.load(path)[:-5])
    assert_refused(run_pc2d("scene", "info", scenes / SCENE), "intensity.npy", "rows")


def test_corrupt_scene_meta(scenes: Path, tmp_path: Path) -> None:
    (scenes / SCENE / "meta.json").write_text('{"dataset": "semantickitti", ')
    assert_refused(run_pc2d(*generate_args(scenes, tmp_path / "pc2d")), "meta.json")


def test_scene_info_of_a_folder_that_is_not_a_scene(tmp_path: Path) -> None:
    assert_refused(run_pc2d("scene", "info", tmp_path), tmp_path, "meta.json missing")


def test_generate_from_a_folder_without_scenes(tmp_path: Path) -> None:
    (tmp_path / "nothing").mkdir()
    assert_refused(run_pc2d(*generate_args(tmp_path / "nothing", tmp_path / "pc2d")), "nothing", "pc2d prepare")


def test_predict_with_a_file_that_is_not_a_3d_checkpoint(sk_tiny: Path, tmp_path: Path) -> None:
    import torch

    other = tmp_path / "model2d.pt"
    torch.save({"format": "pc2d-models2d-v1", "model": {}}, other)
    assert_refused(run_pc2d(*predict_args(sk_tiny, other, tmp_path / "pred")), "model2d.pt", "not a pc2d 3D")
    assert not (tmp_path / "pred").exists()


def test_pseudo_label_with_a_missing_ensemble_file(sk_scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "pseudo"
    assert_refused(run_pc2d("pseudo-label", "--scenes", sk_scenes, "--ensemble", tmp_path / "none.yaml", "--out",
                            out, "--preset", "tiny", "--quiet"), "none.yaml")
    assert snapshot(out) == {}


def train_without_pseudo_labels(sk_tiny: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    assert_refused(run_pc2d("train-3d", "--dataset", "semantickitti", "--root", sk_tiny, "--out", out,
                            "--preset", "tiny", "--labels", tmp_path / "no_pseudo"), "no_pseudo", "not found")
    return out


def test_train_3d_from_a_missing_pseudo_label_tree(sk_tiny: Path, tmp_path: Path) -> None:
    train_without_pseudo_labels(sk_tiny, tmp_path)


def test_train_3d_refused_leaves_no_output(sk_tiny: Path, tmp_path: Path) -> None:
    assert snapshot(train_without_pseudo_labels(sk_tiny, tmp_path)) == {}


def test_export_las_with_a_labels_file_that_is_not_npy(sk_scenes: Path, tmp_path: Path) -> None:
    labels = tmp_path / "labels.npy"
    labels.write_text("not an array")
    out = tmp_path / "scene.las"
    assert_refused(run_pc2d("scene", "export-las", sk_scenes / SCENE, out, "--labels", labels), "labels.npy")
    assert not out.exists()


def test_a_write_that_names_no_file_is_one_error_naming_the_output_and_keeps_its_previous_version(
        tmp_path: Path, monkeypatch) -> None:
    import torch

    from pc2d.cli import error_line
    from pc2d.io import save_torch, write_npy

    def short_write(*args, **kwargs):
        raise OSError("58444 requested and 49120 written")  # numpy's message on a full disk: no errno, no file

    arrays, ckpt = tmp_path / "scores.npy", tmp_path / "last.pt"
    write_npy(arrays, np.arange(3))
    save_torch(ckpt, {"format": "x", "v": 1})
    monkeypatch.setattr(np, "save", short_write)
    with pytest.raises(OSError) as e:
        write_npy(arrays, np.arange(5))
    message, status = error_line(e.value)
    assert status == 2 and message.startswith(f"{arrays}: could not be written (58444 requested and 49120 "
                                              "written; ") and " MiB free on its disk)" in message
    monkeypatch.setattr(torch, "save", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("unexpected pos 152")))
    with pytest.raises(OSError, match=r"could not be written \(unexpected pos 152; \d+ MiB free") as e:
        save_torch(ckpt, {"format": "x", "v": 2})
    assert e.value.filename == str(ckpt)
    monkeypatch.undo()
    assert np.load(arrays).tolist() == [0, 1, 2] and torch.load(ckpt, weights_only=True)["v"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.pt", "scores.npy"]  # no temporary left behind
