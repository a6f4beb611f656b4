"""Atomic writes: an interrupted run leaves the old artifact or the new one, never half of one."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling path; on success rename it onto ``path`` (file or directory)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    _remove(tmp)
    try:
        try:
            yield tmp
        except OSError as e:
            if e.filename is not None:  # the OS named the file: the CLI's message says what to do
                raise
            raise write_error(path, e) from e
        if path.is_dir() and tmp.is_dir():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        _remove(tmp)


def write_error(path: Path, error: BaseException) -> OSError:
    """An ``OSError`` naming the output that could not be written, with the free space of its disk, for the
    failures whose own message names no file and rarely says that the disk is full (numpy's short write, the
    RuntimeError of torch's zip writer); the CLI turns it into one line (``pc2d.cli.os_error_line``)."""
    try:
        free = f"{shutil.disk_usage(path.parent).free / 2**20:.0f} MiB free on its disk"
    except OSError:
        free = "free space unknown"
    reason = getattr(error, "strerror", None) or str(error).strip().splitlines()[0][:160] or type(error).__name__
    return OSError(getattr(error, "errno", None), f"could not be written ({reason}; {free})", str(path))


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    elif p.exists() or p.is_symlink():
        p.unlink()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode())


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON atomically."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def write_npy(path: str | Path, array: np.ndarray) -> None:
    """Save ``array`` as ``.npy`` atomically (memory-mappable with ``np.load(mmap_mode='r')``)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def save_torch(path: str | Path, record: dict[str, Any]) -> None:
    """``torch.save`` a record atomically (an interrupted save leaves the previous file)."""
    import torch

    with atomic_path(path) as tmp:
        try:
            torch.save(record, tmp)
        except RuntimeError as e:  # torch reports a short write (a full disk) as a RuntimeError of its zip writer
            raise write_error(Path(path), e) from e


def load_torch(path: str | Path, fmt: str, what: str = "checkpoint") -> dict[str, Any]:
    """Load a record saved by ``save_torch`` with ``weights_only=True`` and check its ``format`` tag.

    A missing, truncated, corrupt or foreign file is one ``DataError`` naming the file.
    """
    import torch

    from pc2d.errors import DataError

    path = Path(path)
    if not path.is_file():
        raise DataError(path, f"{what} not found")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises RuntimeError, EOFError, UnpicklingError, BadZipFile... for broken files
        detail = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
        raise DataError(path, f"not a readable {what} (truncated or corrupt?): {detail}") from e
    if not isinstance(record, dict) or record.get("format") != fmt:
        raise DataError(path, f"not a pc2d {what} (expected format {fmt!r})")
    return record
