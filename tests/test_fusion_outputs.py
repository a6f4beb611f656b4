"""What `pc2d pseudo-label` writes: native files read back by the dataset readers and `evaluate`, resume, ranks."""

import filecmp
from pathlib import Path

import numpy as np
import pytest
from test_fusion_scene import cfg, make_scene, oracle
from typer.testing import CliRunner

from pc2d.datasets import semantickitti
from pc2d.fusion import outputs
from pc2d.fusion.run import pseudo_label_scenes, shard
from pc2d.scenes.scene import Scene, write_scene
from pc2d.taxonomy import get_mapping

CROPPED_RAW = 40  # road: what the 3 cropped points of every scan really are


def write_dataset(root: Path, scenes: list[Scene]) -> None:
    """A SemanticKITTI-format root whose scans are the scenes' original scans (cropped points included)."""
    for sc in scenes:
        for i, frame in enumerate(sc.scans):
            raw = sc.scan_values(np.asarray(sc.labels), i, fill=CROPPED_RAW)
            d = root / "sequences" / sc.meta["sequence"]
            semantickitti.write_points(d / "velodyne" / f"{frame}.bin", np.zeros((len(raw), 4), np.float32))
            semantickitti.write_labels(d / "labels" / f"{frame}.label", raw)


def second_scene(root: Path, first: Scene) -> Scene:
    """The same geometry as frames 000002-000003 of sequence 00."""
    arrays = {n: np.asarray(first.array(n)) for n in ("points", "intensity", "labels", "label_source", "scan_index",
                                                       "point_index", "scan_sizes", "poses", "normals")}
    meta = {**first.meta, "scans": ["000002", "000003"], "name": root.name}
    return write_scene(root, arrays, meta)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> list[Scene]:
    base = tmp_path_factory.mktemp("fusion_out") / "scenes"
    a, _ = make_scene(base / "00_000000_000001")
    return [a, second_scene(base / "00_000002_000003", a)]


def tree(root: Path) -> dict[str, Path]:
    """Every file under ``root`` except the timings (the only run-dependent file)."""
    return {str(p.relative_to(root)): p for p in root.rglob("*") if p.is_file() and p.name != "timings.json"}


def assert_same_tree(a: Path, b: Path) -> None:
    ta, tb = tree(a), tree(b)
    assert sorted(ta) == sorted(tb)
    for k in ta:
        assert filecmp.cmp(ta[k], tb[k], shallow=False), k


@pytest.fixture(scope="module")
def reference(scenes, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    assert pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(), out, progress=False) == [
        s.name for s in scenes]
    return out


def test_native_files_read_back_through_the_readers_and_evaluate(scenes, reference, tmp_path) -> None:
    from pc2d.datasets.evaluate import evaluate

    inverse = get_mapping("semantickitti", "common10").inverse
    for sc in scenes:
        res = outputs.load_result(reference, sc.name)
        for i, frame in enumerate(sc.scans):
            size = int(sc.scan_sizes[i])
            raw = semantickitti.read_labels(semantickitti.prediction_path(reference, "00", frame), size) & 0xFFFF
            internal = np.load(reference / "sequences" / "00" / "pseudo_internal" / f"{frame}.npy")
            conf = np.load(reference / "sequences" / "00" / "pseudo_confidence" / f"{frame}.npy")
            assert raw.shape == internal.shape == conf.shape == (size,)
            assert np.array_equal(raw, inverse[internal])
            assert np.array_equal(internal, sc.scan_values(res.label, i))
            kept = np.asarray(sc.point_index)[np.asarray(sc.scan_index) == i]
            cropped = np.setdiff1d(np.arange(size), kept)
            assert len(cropped) == 3 and (raw[cropped] == 0).all() and (conf[cropped] == 0).all()
    write_dataset(tmp_path, scenes)
    ev = evaluate("semantickitti", tmp_path, reference, "common10", progress=False)
    seen_fraction = np.mean(np.concatenate([outputs.load_result(reference, s.name).seen > 0 for s in scenes]))
    # every seen point is right (oracle), every unseen or cropped labelled point is a miss
    assert ev.num_scans == 4
    assert ev.confusion.matrix.trace() == sum(int((outputs.load_result(reference, s.name).seen > 0).sum())
                                              for s in scenes)
    assert 0.3 < seen_fraction < 1.0


def test_write_distributions_adds_each_scans_fused_distributions(scenes, reference, tmp_path) -> None:
    """fusion.write_distributions: per scan, one float16 row per point that sums to 1 where the scene's vote saw
    it and whose argmax is the pseudo-label; zero for cropped and unseen points. Off (the reference): none."""
    assert not list(reference.glob("sequences/*/pseudo_distribution"))
    pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(write_distributions=True), tmp_path, progress=False)
    for sc in scenes:
        seen = outputs.load_result(tmp_path, sc.name).seen > 0
        for i, frame in enumerate(sc.scans):
            dist = np.load(tmp_path / "sequences" / "00" / "pseudo_distribution" / f"{frame}.npy")
            internal = np.load(tmp_path / "sequences" / "00" / "pseudo_internal" / f"{frame}.npy")
            assert dist.dtype == np.float16 and dist.shape == (int(sc.scan_sizes[i]), 11)
            was_seen = sc.scan_values(seen, i, fill=False)
            assert np.allclose(dist[was_seen].astype(np.float32).sum(1), 1.0, atol=1e-2)
            assert np.array_equal(dist[was_seen].argmax(1), internal[was_seen])
            assert (dist[~was_seen] == 0).all() and was_seen.sum() > 0 and (~was_seen).sum() >= 3


def test_resume_after_an_interrupted_scene_gives_identical_files(scenes, reference, tmp_path, monkeypatch) -> None:
    real = outputs.write_native

    def crash_on_second(out, scene, *args):
        if scene.name == scenes[1].name:
            raise KeyboardInterrupt("interrupted")
        return real(out, scene, *args)

    monkeypatch.setattr(outputs, "write_native", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(), tmp_path, progress=False)
    assert outputs.is_finished(tmp_path, scenes[0].name) and not outputs.is_finished(tmp_path, scenes[1].name)
    monkeypatch.setattr(outputs, "write_native", real)
    assert pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(), tmp_path, progress=False) == [
        scenes[1].name]
    assert_same_tree(tmp_path, reference)
    assert pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(), tmp_path, progress=False) == []


def test_ranks_split_the_scenes_and_write_the_same_files(scenes, reference, tmp_path, monkeypatch) -> None:
    assert shard(list("abcde"), 1, 2) == ["b", "d"]
    monkeypatch.setenv("WORLD_SIZE", "2")
    for rank in (1, 0):
        monkeypatch.setenv("RANK", str(rank))
        done = pseudo_label_scenes([s.root for s in scenes], oracle(), cfg(), tmp_path, progress=False)
        assert done == [scenes[rank].name]
    assert_same_tree(tmp_path, reference)


def test_nuscenes_pseudo_labels_go_to_lidarseg_files_of_key_frames(scenes, tmp_path) -> None:
    src = scenes[0]
    arrays = {n: np.asarray(src.array(n)) for n in ("points", "intensity", "label_source", "scan_index",
                                                     "point_index", "scan_sizes", "poses", "normals")}
    ns_raw = {70: 30, 10: 17, 48: 26}  # vegetation, car, sidewalk
    arrays["labels"] = np.array([ns_raw[v] for v in np.asarray(src.labels)], np.int32)
    meta = {"dataset": "nuscenes", "sequence": "scene-0001", "scans": ["tok_a", "tok_b"],
            "key_frame": [True, False]}
    sc = write_scene(tmp_path / "scene-0001", arrays, meta)
    out = tmp_path / "out"
    pseudo_label_scenes([sc.root], oracle(), cfg(), out, progress=False)
    files = sorted(p.name for p in (out / "lidarseg" / "train").iterdir())
    assert files == ["tok_a_lidarseg.bin"]
    labels = np.fromfile(out / "lidarseg" / "train" / "tok_a_lidarseg.bin", dtype=np.uint8)
    internal = np.load(out / "pseudo_internal" / "tok_a.npy")
    assert labels.size == int(sc.scan_sizes[0]) == internal.size
    assert np.array_equal(labels, get_mapping("nuscenes", "common10").inverse[internal])
    assert set(np.unique(labels)) <= {0, 17, 26, 30}


def test_cli_reports_a_folder_without_scenes_in_one_line(tmp_path) -> None:
    from pc2d.cli import app

    (tmp_path / "ens.yaml").write_text("taxonomy: common10\nmembers: [{modality: intensity}]\n")
    r = CliRunner().invoke(app, ["pseudo-label", "--scenes", str(tmp_path), "--ensemble", str(tmp_path / "ens.yaml"),
                                 "--out", str(tmp_path / "out"), "--preset", "tiny"])
    assert r.exit_code != 0
    assert "no prepared scenes" in str(r.exception)


TORCHRUN_SCRIPT = '''
import sys
sys.path.insert(0, {tests!r})
from test_fusion_scene import cfg, oracle
from pc2d.fusion.run import pseudo_label_scenes
from pc2d.runtime import process_group
with process_group("cpu"):
    pseudo_label_scenes(sys.argv[2:], oracle(), cfg(), sys.argv[1], progress=False)
'''


@pytest.mark.slow
def test_torchrun_with_two_gloo_processes_writes_the_single_process_files(scenes, reference, tmp_path) -> None:
    import subprocess
    import sys

    script = tmp_path / "run.py"
    script.write_text(TORCHRUN_SCRIPT.format(tests=str(Path(__file__).parent)))
    out = tmp_path / "out"
    subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29517",
                    str(script), str(out), *[str(s.root) for s in scenes]], check=True, timeout=600)
    assert_same_tree(out, reference)
