"""The disk at 3 a.m.: operating-system errors and interruptions end as one line, exit 2 (130), no traceback."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from faultkit import assert_refused, predict_args, prepare_args, run_pc2d, snapshot

INTERRUPTED = "interrupted; run the same command again to resume"


def fail_with(errnum: int):
    """A stand-in for ``np.save`` that fails as the operating system does."""
    def save(file, *args, **kwargs):
        raise OSError(errnum, os.strerror(errnum), str(file))
    return save


@pytest.mark.parametrize("errnum, hint", [(errno.ENOSPC, "disk is full"), (errno.EROFS, "read-only"),
                                          (errno.EACCES, "permission denied"), (errno.EDQUOT, "quota")])
def test_os_error_while_writing_a_scene(sk_tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        errnum: int, hint: str) -> None:
    import pc2d.scenes.scene

    monkeypatch.setattr(pc2d.scenes.scene.np, "save", fail_with(errnum))
    out = tmp_path / "out"
    run = run_pc2d(*prepare_args(sk_tiny, out))
    assert_refused(run, ".npy", hint)
    assert [p.name for p in out.iterdir() if p.name != ".pc2d.lock"] == ["prepare.json"]  # no half scene


def test_read_only_output_folder(sk_tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_mkdir = Path.mkdir

    def mkdir(self: Path, *args, **kwargs) -> None:
        if self.name == "out":
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out")), tmp_path / "out", "read-only",
                   "another --out")


def test_out_is_an_existing_file(sk_tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.write_text("not a folder")
    assert_refused(run_pc2d(*prepare_args(sk_tiny, out)), out)
    assert out.read_text() == "not a folder"


def test_out_below_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "sim"
    assert_refused(run_pc2d("simulate", "--preset", "tiny", "--out", out, "--no-progress"), out, "is a file")


def test_ctrl_c_exits_130_and_says_how_to_resume(sk_tiny: Path, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    import pc2d.scenes.prepare

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pc2d.scenes.prepare, "write_scene", interrupted)
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out")), INTERRUPTED, code=130)


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    run = run_pc2d("--debug", *prepare_args(tmp_path / "empty", tmp_path / "out"))
    assert run.code == 2 and "Traceback" in run.output and "empty/sequences" in run.output
    assert "PC2D_DEBUG" not in os.environ  # in-process calls after this one are not in debug mode


def test_debug_environment_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PC2D_DEBUG", "1")
    (tmp_path / "empty").mkdir()
    run = run_pc2d(*prepare_args(tmp_path / "empty", tmp_path / "out"))
    assert run.code == 2 and "Traceback" in run.output


def test_unexpected_error_is_one_line_pointing_to_debug(sk_tiny: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import pc2d.scenes.prepare

    def bug(*args, **kwargs):
        raise RuntimeError("something inside a library")

    monkeypatch.setattr(pc2d.scenes.prepare, "write_scene", bug)
    run = run_pc2d(*prepare_args(sk_tiny, tmp_path / "out"))
    assert_refused(run, "RuntimeError", "something inside a library", "--debug", code=1)


def test_usage_error_is_click_s_message(tmp_path: Path) -> None:
    run = run_pc2d("prepare", "--no-such-option")
    assert run.code == 2 and "No such option" in run.output and "Traceback" not in run.output


@contextmanager
def lock_held_elsewhere(folder: Path) -> Iterator[None]:
    """Another process holding ``folder``'s lock, as a running pc2d does."""
    folder.mkdir(parents=True, exist_ok=True)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT);"
         "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)", str(folder / ".pc2d.lock")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield
    finally:
        holder.kill()
        holder.wait()


def second_writer_args(command: str, root: Path, out: Path, checkpoint: Path, scenes: Path) -> list[object]:
    """The arguments of ``command`` writing into ``out``."""
    if command == "prepare":
        return prepare_args(root, out)
    if command == "simulate":
        return ["simulate", "--preset", "tiny", "--out", out, "--no-progress"]
    if command == "predict":
        return predict_args(root, checkpoint, out)
    if command == "generate":
        return ["generate", "--scenes", scenes, "--out", out, "--preset", "tiny", "--quiet"]
    return ["train-3d", "--dataset", "semantickitti", "--root", root, "--out", out, "--preset", "tiny"]


@pytest.mark.parametrize("command", ["prepare", "simulate", "predict", "generate", "train-3d"])
def test_second_writer_fails_at_once(sk_tiny: Path, tmp_path: Path, checkpoints: tuple[Path, Path],
                                     sk_scenes: Path, command: str) -> None:
    out = tmp_path / "out"
    with lock_held_elsewhere(out):
        before = snapshot(out)
        run = run_pc2d(*second_writer_args(command, sk_tiny, out, checkpoints[0], sk_scenes))
        assert_refused(run, out, "another pc2d process")
        assert snapshot(out) == before


def test_lock_of_a_killed_process_is_no_obstacle(sk_tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / ".pc2d.lock").write_text("")  # left by a run killed with SIGKILL: the kernel released its flock
    run = run_pc2d(*prepare_args(sk_tiny, out))
    assert run.code == 0, run.output


def test_failed_run_leaves_no_new_output_folder(tmp_path: Path) -> None:
    root = tmp_path / "sk" / "sequences" / "00" / "velodyne"
    root.mkdir(parents=True)
    np.zeros((3, 4), np.float32).tofile(root / "000000.bin")  # no poses.txt
    out = tmp_path / "out"
    assert_refused(run_pc2d(*prepare_args(tmp_path / "sk", out)), "poses.txt")
    assert not out.exists()


def test_out_of_memory_is_one_line_with_advice(sk_tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import pc2d.scenes.prepare

    def oom(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(pc2d.scenes.prepare, "add_normals", oom)
    assert_refused(run_pc2d(*prepare_args(sk_tiny, tmp_path / "out")), "out of memory", "batch_size")
