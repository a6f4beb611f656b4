"""Output folders that are honest about what they reuse.

Every stage that skips finished work holds a lock on its output folder while it writes (a second writer fails
at once), removes the temporaries that dead processes left there (``.NAME.tmp-PID``, ``.NAME.old-PID`` of
``pc2d.io.atomic_path``; readers never accept names that start with a dot), and records a *fingerprint* of what
made the output (settings, identity of the inputs) in its provenance file. A re-run with the same fingerprint
resumes; one with another fingerprint refuses, naming what changed, unless ``--force`` removes the old output.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import re
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from pc2d.errors import DataError
from pc2d.runtime import dist_env

LOCK_NAME = ".pc2d.lock"
TEMP_NAME = re.compile(r"\..+\.(?:tmp|old)-(\d+)")
_HELD: dict[Path, int] = {}  # folders this process has locked (re-entrant: a stage may call another one)


@contextlib.contextmanager
def output_lock(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder/.pc2d.lock`` (created with ``folder``) for the block; another holder -> ``DataError`` now.

    The lock is an advisory ``flock``: the kernel releases it when its process dies, so a killed run never
    leaves a stale lock behind. Under ``torchrun`` only rank 0 locks (the ranks share the folder by design).
    """
    folder = Path(folder)
    key = folder.resolve()
    if key in _HELD or not dist_env().main:
        _HELD[key] = _HELD.get(key, 0) + 1
        try:
            yield folder
        finally:
            _release(key)
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise DataError(folder, f"another pc2d process is writing here (it holds {LOCK_NAME}); wait for it to "
                                "finish or choose another --out") from None
    _HELD[key] = 1
    try:
        remove_stale_temporaries(folder)
        yield folder
    except BaseException:
        if created and [p.name for p in folder.iterdir()] == [LOCK_NAME]:  # a run that failed before writing
            (folder / LOCK_NAME).unlink()
            folder.rmdir()
        raise
    finally:
        _release(key)
        os.close(fd)  # closing the descriptor releases the flock


def _release(key: Path) -> None:
    _HELD[key] -= 1
    if not _HELD[key]:
        del _HELD[key]


def remove_stale_temporaries(folder: str | Path) -> int:
    """Remove the temporaries of dead processes anywhere under ``folder``; returns how many were removed."""
    removed = 0
    for parent, dirs, files in os.walk(folder):
        for name in [*dirs, *files]:
            m = TEMP_NAME.fullmatch(name)
            if m and not _alive(int(m.group(1))):
                remove(Path(parent) / name)
                removed += 1
        dirs[:] = [d for d in dirs if not TEMP_NAME.fullmatch(d)]
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def file_digest(path: str | Path) -> str:
    """sha256 of a file (the identity of a checkpoint, whatever its name)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_record(path: str | Path) -> dict[str, Any] | None:
    """A provenance JSON file, or None when there is none (a broken one is an error naming it)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DataError(path, f"not a readable provenance file ({e}); remove it and the outputs beside it, or "
                              "rerun with --force") from None
    if not isinstance(record, dict):
        raise DataError(path, "not a pc2d provenance file (not a JSON object)")
    return record


def changes(old: Any, new: Any, prefix: str = "") -> list[str]:
    """``key: old -> new`` for every leaf that differs between two JSON-like values."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            out += changes(old.get(k, "<missing>"), new.get(k, "<missing>"), f"{prefix}{k}.")
        return out
    return [] if old == new else [f"{prefix.rstrip('.') or 'fingerprint'}: {old} -> {new}"]


def check_fingerprint(record_path: str | Path, fingerprint: dict[str, Any], force: bool,
                      outputs: Iterable[Path], what: str) -> None:
    """Refuse to reuse or extend outputs made with another fingerprint; ``force`` removes them first.

    ``outputs`` are the files and folders the stage writes beside its record (the record included), as the
    stage knows them; nothing else is ever removed.
    """
    record_path = Path(record_path)
    record = read_record(record_path)
    if record is None:
        return
    diff = changes(record.get("fingerprint", "<none: written by an older pc2d>"), json_like(fingerprint))
    if not diff:
        return
    folder = record_path.parent
    if not force:
        shown = "; ".join(diff[:4]) + (f"; and {len(diff) - 4} more" if len(diff) > 4 else "")
        raise DataError(folder, f"holds {what} made with other settings or inputs ({shown}); rerun with --force "
                                "to replace them, or choose another --out")
    for path in outputs:
        remove(path)


def remove(path: Path) -> None:
    """Remove a file, link or folder tree if it exists."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def json_like(value: Any) -> Any:
    """A value as it reads back from JSON (tuples become lists, paths strings), so that records compare."""
    return json.loads(json.dumps(value, default=str))
