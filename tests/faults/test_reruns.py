"""Re-running commands with other settings without reading the docs: refused, naming what changed; never mixed."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from faultkit import assert_refused, copy, predict_args, prepare_args, run_pc2d, snapshot, tiny_checkpoint

DEAD_PID = 2**22 + 12345  # above the kernel's pid_max default: no such process


def simulate_args(out: Path, *extra: object) -> list[object]:
    return ["simulate", "--preset", "tiny", "--out", out, "--no-progress", *extra]


# ---------------------------------------------------------------- simulate


@pytest.mark.parametrize("extra, changed", [(["--seed", "1"], "seed: 0 -> 1"), (["--scans", "5"], "num_scans"),
                                            (["lidar.range_noise=0.5"], "lidar.range_noise")])
def test_simulate_into_a_root_of_another_config(sk_root: Path, extra: list[str], changed: str) -> None:
    before = snapshot(sk_root)
    assert_refused(run_pc2d(*simulate_args(sk_root, *extra)), sk_root, changed, "--force")
    assert snapshot(sk_root) == before


def test_simulate_same_config_again_changes_nothing(sk_root: Path) -> None:
    before = snapshot(sk_root)
    run = run_pc2d(*simulate_args(sk_root))
    assert run.code == 0, run.output
    assert {k: v for k, v in snapshot(sk_root).items() if k != "pc2d_simulation.json"} == {
        k: v for k, v in before.items() if k != "pc2d_simulation.json"}


def test_simulate_removes_the_stale_temporary_of_a_killed_run(sk_root: Path) -> None:
    stale = sk_root / "sequences" / f".01.tmp-{DEAD_PID}"
    (stale / "velodyne").mkdir(parents=True)
    (stale / "velodyne" / "000000.bin").write_bytes(b"\0" * 16)
    run = run_pc2d(*simulate_args(sk_root))
    assert run.code == 0, run.output
    assert not stale.exists()


def test_simulate_force_replaces_the_old_dataset(sk_root: Path) -> None:
    old = snapshot(sk_root)
    run = run_pc2d(*simulate_args(sk_root, "--seed", "1", "--scans", "3", "--force"))
    assert run.code == 0, run.output
    record = json.loads((sk_root / "pc2d_simulation.json").read_text())
    assert record["config"]["seed"] == 1 and record["config"]["num_scans"] == 3
    assert len(list((sk_root / "sequences" / "00" / "velodyne").iterdir())) == 3
    assert snapshot(sk_root)["sequences/00/velodyne/000000.bin"] != old["sequences/00/velodyne/000000.bin"]


def test_simulate_nuscenes_other_seed(ns_root: Path) -> None:
    before = snapshot(ns_root)
    assert_refused(run_pc2d(*simulate_args(ns_root, "--format", "nuscenes", "--seed", "3")), "seed: 0 -> 3")
    assert snapshot(ns_root) == before


# ---------------------------------------------------------------- prepare


@pytest.fixture
def scenes(sk_scenes: Path, tmp_path: Path) -> Path:
    """A private copy of the prepared tiny scenes."""
    return copy(sk_scenes, tmp_path / "scenes")


@pytest.mark.parametrize("override, changed", [("scans_per_scene=6", "scans_per_scene: 4 -> 6"),
                                               ("equalise=false", "equalise: True -> False"),
                                               ("normals_knn=12", "normals_knn: 10 -> 12")])
def test_prepare_again_with_other_settings(sk_tiny: Path, scenes: Path, override: str, changed: str) -> None:
    before = snapshot(scenes)
    assert_refused(run_pc2d(*prepare_args(sk_tiny, scenes, override)), scenes, changed, "--force")
    assert snapshot(scenes) == before


def test_prepare_another_root_into_the_same_folder(sk_root: Path, scenes: Path) -> None:
    before = snapshot(scenes)
    assert_refused(run_pc2d(*prepare_args(sk_root, scenes)), "root:")
    assert snapshot(scenes) == before


def test_prepare_again_with_the_same_settings_resumes(sk_tiny: Path, scenes: Path) -> None:
    before = snapshot(scenes)
    shutil.rmtree(scenes / "00_000004_000007")
    run = run_pc2d(*prepare_args(sk_tiny, scenes))
    assert run.code == 0 and "3 scene(s)" in run.output, run.output
    arrays = {k: v for k, v in before.items() if k.endswith(".npy")}  # meta.json names its own folder
    assert {k: v for k, v in snapshot(scenes).items() if k.endswith(".npy")} == arrays


def test_prepare_force_replaces_every_old_scene(sk_tiny: Path, scenes: Path) -> None:
    run = run_pc2d(*prepare_args(sk_tiny, scenes, "scans_per_scene=6", "--force"))
    assert run.code == 0, run.output
    assert sorted(p.name for p in scenes.iterdir() if not p.name.startswith(".")) == [
        "00_000000_000005", "00_000006_000011", "prepare.json"]


def test_prepare_ignores_a_temporary_sequence(sk_root: Path, tmp_path: Path) -> None:
    shutil.copytree(sk_root / "sequences" / "00", sk_root / "sequences" / f".01.tmp-{DEAD_PID}")
    out = tmp_path / "out"
    run = run_pc2d(*prepare_args(sk_root, out))
    assert run.code == 0, run.output
    assert all(p.name.startswith(("00_", ".", "prepare")) for p in out.iterdir())


def test_broken_provenance_file_is_named(sk_tiny: Path, scenes: Path) -> None:
    (scenes / "prepare.json").write_text("{not json")
    before = snapshot(scenes)
    assert_refused(run_pc2d(*prepare_args(sk_tiny, scenes)), "prepare.json", "--force")
    assert snapshot(scenes) == before


# ---------------------------------------------------------------- predict


@pytest.fixture
def predicted(sk_tiny: Path, checkpoints: tuple[Path, Path], tmp_path: Path) -> Path:
    """A prediction folder of checkpoint a on the tiny root."""
    out = tmp_path / "pred"
    run = run_pc2d(*predict_args(sk_tiny, checkpoints[0], out))
    assert run.code == 0 and "predicted 12 scans" in run.output, run.output
    return out


def test_predict_with_a_new_checkpoint_into_an_old_folder(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                          predicted: Path) -> None:
    before = snapshot(predicted)
    assert_refused(run_pc2d(*predict_args(sk_tiny, checkpoints[1], predicted)), predicted, "checkpoint_sha256",
                   "--force")
    assert snapshot(predicted) == before


def test_predict_the_same_checkpoint_again_resumes(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                   predicted: Path) -> None:
    before = snapshot(predicted)
    (predicted / "sequences/00/predictions/000003.label").unlink()
    run = run_pc2d(*predict_args(sk_tiny, checkpoints[0], predicted))
    assert run.code == 0 and "predicted 1 scans" in run.output, run.output
    assert snapshot(predicted) == before


def test_predict_force_replaces_the_old_predictions(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                    predicted: Path) -> None:
    run = run_pc2d(*predict_args(sk_tiny, checkpoints[1], predicted, "--force"))
    assert run.code == 0 and "predicted 12 scans" in run.output, run.output
    record = json.loads((predicted / "predict.json").read_text())
    assert record["checkpoint"] == str(checkpoints[1])


def test_predict_a_renamed_copy_of_the_same_checkpoint_resumes(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                               predicted: Path, tmp_path: Path) -> None:
    renamed = tmp_path / "renamed.pt"
    shutil.copy(checkpoints[0], renamed)
    run = run_pc2d(*predict_args(sk_tiny, renamed, predicted))
    assert run.code == 0 and "predicted 0 scans" in run.output, run.output


def test_predict_default_split_missing_from_the_root(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                     tmp_path: Path) -> None:
    args = predict_args(sk_tiny, checkpoints[0], tmp_path / "pred")
    args[args.index("--split") + 1] = "test"
    assert_refused(run_pc2d(*args), sk_tiny, "test-split")
    assert not (tmp_path / "pred").exists()


def test_predict_empty_scans_get_empty_prediction_files(sk_root: Path, checkpoints: tuple[Path, Path],
                                                        tmp_path: Path) -> None:
    (sk_root / "sequences/00/velodyne/000002.bin").write_bytes(b"")
    (sk_root / "sequences/00/labels/000002.label").write_bytes(b"")
    run = run_pc2d(*predict_args(sk_root, checkpoints[0], tmp_path / "pred"))
    assert run.code == 0 and "predicted 12 scans" in run.output, run.output
    assert (tmp_path / "pred/sequences/00/predictions/000002.label").stat().st_size == 0


def test_predict_checkpoint_without_config(checkpoints: tuple[Path, Path], sk_tiny: Path, tmp_path: Path) -> None:
    import torch

    state = torch.load(checkpoints[0], weights_only=True)
    del state["config"]
    bad = tmp_path / "noconfig.pt"
    torch.save(state, bad)
    assert_refused(run_pc2d(*predict_args(sk_tiny, bad, tmp_path / "pred")), "noconfig.pt", "config")


def test_predict_truncated_checkpoint(checkpoints: tuple[Path, Path], sk_tiny: Path, tmp_path: Path) -> None:
    bad = tmp_path / "cut.pt"
    bad.write_bytes(checkpoints[0].read_bytes()[:1000])
    assert_refused(run_pc2d(*predict_args(sk_tiny, bad, tmp_path / "pred")), "cut.pt", "truncated or corrupt")


def test_predict_ignores_a_temporary_sequence_of_the_dataset(sk_root: Path, checkpoints: tuple[Path, Path],
                                                             tmp_path: Path) -> None:
    shutil.copytree(sk_root / "sequences" / "00", sk_root / "sequences" / f".01.tmp-{os.getpid()}")
    run = run_pc2d(*predict_args(sk_root, checkpoints[0], tmp_path / "pred"))
    assert run.code == 0 and "predicted 12 scans" in run.output, run.output
    assert [p.name for p in (tmp_path / "pred" / "sequences").iterdir()] == ["00"]


# ---------------------------------------------------------------- evaluate, train-3d


def test_evaluate_prediction_of_a_scan_the_dataset_lacks(sk_tiny: Path, predicted: Path) -> None:
    np.zeros(3, np.uint32).tofile(predicted / "sequences/00/predictions/000099.label")
    assert_refused(run_pc2d("evaluate", "--dataset", "semantickitti", "--root", sk_tiny, "--pred", predicted),
                   "000099.label", "does not have")


def test_evaluate_prediction_with_the_wrong_count(sk_tiny: Path, predicted: Path) -> None:
    path = predicted / "sequences/00/predictions/000004.label"
    path.write_bytes(path.read_bytes()[:-4])
    assert_refused(run_pc2d("evaluate", "--dataset", "semantickitti", "--root", sk_tiny, "--pred", predicted),
                   "000004.label")


def test_resume_from_another_architecture(sk_tiny: Path, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    tiny_checkpoint(run_dir / "last.pt", 0)
    before = snapshot(run_dir)
    args = ["train-3d", "--dataset", "semantickitti", "--root", sk_tiny, "--out", run_dir, "--preset", "tiny",
            "--resume"]
    assert_refused(run_pc2d(*args, "model.arch=minkunet-w16-small"), "last.pt", "model.arch")
    assert snapshot(run_dir) == before


# ---------------------------------------------------------------- pseudo-label


@pytest.fixture
def oracle_ensemble(monkeypatch: pytest.MonkeyPatch):
    """``pc2d pseudo-label`` with a ground-truth oracle instead of trained 2D models (noise picks the oracle)."""
    import pc2d.models2d.ensemble
    from pc2d.fusion.predictors import OracleMember
    from pc2d.models2d.ensemble import Ensemble

    def load(path, device="cpu"):
        return Ensemble("common10", [OracleMember("common10", noise=float(Path(path).stem))])

    monkeypatch.setattr(pc2d.models2d.ensemble, "load_ensemble", load)


def pseudo_args(scenes: Path, out: Path, noise: str, *extra: object) -> list[object]:
    return ["pseudo-label", "--scenes", scenes, "--ensemble", f"{noise}.yaml", "--out", out, "--preset", "tiny",
            "--quiet", "placement.width=128", "placement.height=64", *extra]  # the oracle records no view size


@pytest.fixture
def pseudo(sk_scenes: Path, tmp_path: Path, oracle_ensemble) -> Path:
    out = tmp_path / "pseudo"
    run = run_pc2d(*pseudo_args(sk_scenes, out, "0.0"))
    assert run.code == 0 and "labelled 3 scene(s)" in run.output, run.output
    return out


@pytest.mark.parametrize("noise, extra, changed", [("0.0", ["smooth_k=4"], "config.smooth_k"),
                                                   ("0.3", [], "ensemble_sha256")])
def test_pseudo_label_again_with_other_settings_or_ensemble(sk_scenes: Path, pseudo: Path, noise: str,
                                                            extra: list[str], changed: str) -> None:
    before = snapshot(pseudo)
    assert_refused(run_pc2d(*pseudo_args(sk_scenes, pseudo, noise, *extra)), pseudo, changed, "--force")
    assert snapshot(pseudo) == before


def test_pseudo_label_same_settings_skips_finished_scenes(sk_scenes: Path, pseudo: Path) -> None:
    before = snapshot(pseudo)
    run = run_pc2d(*pseudo_args(sk_scenes, pseudo, "0.0"))
    assert run.code == 0 and "labelled 0 scene(s)" in run.output, run.output
    assert snapshot(pseudo) == before


def test_pseudo_label_force_relabels_everything(sk_scenes: Path, pseudo: Path) -> None:
    run = run_pc2d(*pseudo_args(sk_scenes, pseudo, "0.3", "--force"))
    assert run.code == 0 and "labelled 3 scene(s)" in run.output, run.output


def test_pseudo_label_ignores_a_half_written_scene(sk_scenes: Path, tmp_path: Path, oracle_ensemble) -> None:
    scenes = copy(sk_scenes, tmp_path / "scenes")
    shutil.copytree(scenes / "00_000000_000003", scenes / f".00_000012_000015.tmp-{DEAD_PID}")
    run = run_pc2d(*pseudo_args(scenes, tmp_path / "pseudo", "0.0"))
    assert run.code == 0 and "labelled 3 scene(s)" in run.output, run.output


# ---------------------------------------------------------------- killed mid-run


def test_simulate_killed_then_resumed_is_byte_identical(sk_tiny: Path, tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sim"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-m", "pc2d.cli", *map(str, simulate_args(out))], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not list(out.glob("sequences/.00.tmp-*/velodyne/000003.bin")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list(out.glob("sequences/.00.tmp-*")), "the run finished before it could be killed"
    run = run_pc2d(*simulate_args(out))
    assert run.code == 0, run.output
    assert snapshot(out) == snapshot(sk_tiny)


# ---------------------------------------------------------------- generate


def test_generate_again_with_another_seed(sk_scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "pc2d"
    args = ["generate", "--scenes", sk_scenes, "--out", out, "--preset", "tiny", "--split", "train", "--quiet",
            "views.counts.car=1", "views.counts.conic=0", "views.counts.top=0", "views.counts.bottom=0"]
    assert run_pc2d(*args).code == 0
    before = snapshot(out)
    assert_refused(run_pc2d(*args, "--seed", "1"), "info.json", "seed: 0 -> 1", "--out")
    assert snapshot(out) == before


def test_evaluate_nuscenes_prediction_of_an_unknown_token(ns_tiny: Path, tmp_path: Path) -> None:
    pred = tmp_path / "pred" / "lidarseg" / "test"
    pred.mkdir(parents=True)
    np.zeros(3, np.uint8).tofile(pred / f"{'0' * 32}_lidarseg.bin")
    assert_refused(run_pc2d("evaluate", "--dataset", "nuscenes", "--root", ns_tiny, "--pred", tmp_path / "pred"),
                   f"{'0' * 32}_lidarseg.bin", "does not have")


def test_prepare_interrupted_with_ctrl_c_then_resumed(sk_tiny: Path, tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out, clean = tmp_path / "out", tmp_path / "clean"
    args = [str(a) for a in prepare_args(sk_tiny, out, "scans_per_scene=1")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # Ctrl-C as a terminal sends it: the child gets SIGINT's default action even where this test runs with SIGINT
    # ignored (a background job of a non-interactive shell), which would make Python ignore it too
    proc = subprocess.Popen([sys.executable, "-m", "pc2d.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not (out / "00_000000_000000" / "meta.json").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate()
    assert proc.returncode == 130 and "interrupted; run the same command again to resume" in output, output
    assert "Traceback" not in output
    assert len([p for p in out.iterdir() if p.name.startswith("00_")]) < 12, "finished before the interrupt"
    assert run_pc2d(*prepare_args(sk_tiny, out, "scans_per_scene=1")).code == 0
    assert run_pc2d(*prepare_args(sk_tiny, clean, "scans_per_scene=1")).code == 0

    def arrays(folder: Path) -> dict[str, str]:
        return {k: v for k, v in snapshot(folder).items() if k.endswith(".npy")}

    assert arrays(out) == arrays(clean) and len(arrays(out)) == 12 * 9


def test_simulate_never_writes_into_a_dataset_it_did_not_write(sk_root: Path) -> None:
    (sk_root / "pc2d_simulation.json").unlink()  # as a real SemanticKITTI root
    before = snapshot(sk_root)
    assert_refused(run_pc2d(*simulate_args(sk_root, "--force")), sk_root / "sequences", "not written by")
    assert snapshot(sk_root) == before


def interrupt_on_call(monkeypatch: pytest.MonkeyPatch, module: object, name: str, call: int) -> None:
    """``module.name`` raises KeyboardInterrupt (Ctrl-C) on its ``call``-th call, and works before."""
    real, calls = getattr(module, name), []

    def wrapped(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)


def test_predict_interrupted_then_resumed_is_byte_identical(sk_tiny: Path, checkpoints: tuple[Path, Path],
                                                            predicted: Path, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import pc2d.models3d.predict

    out = tmp_path / "again"
    with monkeypatch.context() as m:
        # Ctrl-C in the second batch of PREDICT_BATCH (4) scans: the first batch's files are written
        interrupt_on_call(m, pc2d.models3d.predict, "_batch_probs", 2)
        assert_refused(run_pc2d(*predict_args(sk_tiny, checkpoints[0], out)), "interrupted", code=130)
    assert len(list(out.glob("sequences/00/predictions/*.label"))) == 4
    run = run_pc2d(*predict_args(sk_tiny, checkpoints[0], out))
    assert run.code == 0 and "predicted 8 scans" in run.output, run.output
    assert snapshot(out) == snapshot(predicted)


def test_pseudo_label_interrupted_then_resumed_is_byte_identical(sk_scenes: Path, pseudo: Path, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from pc2d.fusion import outputs

    out = tmp_path / "again"
    with monkeypatch.context() as m:
        interrupt_on_call(m, outputs, "write_meta", 2)
        assert_refused(run_pc2d(*pseudo_args(sk_scenes, out, "0.0")), "interrupted", code=130)
    run = run_pc2d(*pseudo_args(sk_scenes, out, "0.0"))
    assert run.code == 0 and "labelled 2 scene(s)" in run.output, run.output

    def files(folder: Path) -> dict[str, str]:  # timings.json holds seconds
        return {k: v for k, v in snapshot(folder).items() if not k.endswith("timings.json")}

    assert files(out) == files(pseudo)


def test_predict_a_sequence_the_dataset_lacks(sk_tiny: Path, checkpoints: tuple[Path, Path], tmp_path: Path) -> None:
    out = tmp_path / "pred"
    assert_refused(run_pc2d(*predict_args(sk_tiny, checkpoints[0], out, "--sequences", "07")), "07")
    assert not out.exists()
