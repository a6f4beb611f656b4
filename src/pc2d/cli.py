"""The ``pc2d`` command: one sub-command per pipeline stage, registered by each stage package's ``cli.py``.

Stage modules import their heavy dependencies (torch, open3d, transformers) inside the command bodies, so that
``pc2d --help`` stays instant.
"""

from __future__ import annotations

import errno
import os
import sys
import traceback

import typer
from typer.exceptions import TyperException

from pc2d.errors import Pc2dError

app = typer.Typer(
    name="pc2d",
    help=(
        "Multi-view projection for unsupervised domain adaptation in LiDAR semantic segmentation.\n\n"
        "Pipeline: simulate -> prepare -> generate -> train-2d -> pseudo-label -> train-3d -> predict -> "
        "evaluate. `pc2d demo` runs all of it on the embedded synthetic world."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

STAGES = ("sim", "datasets", "scenes", "pc2d_datasets", "models2d", "fusion", "models3d", "pipeline")


def _register_all() -> None:
    import importlib

    for stage in STAGES:
        importlib.import_module(f"pc2d.{stage}.cli").register(app)


_register_all()


@app.callback()
def _options(debug: bool = typer.Option(False, "--debug", envvar="PC2D_DEBUG",
                                        help="Show the full traceback of an error (for bug reports).")) -> None:
    """Root options; ``--debug`` is kept in the environment (for ``main`` and sub-processes, until ``main``
    returns)."""
    if debug:
        os.environ["PC2D_DEBUG"] = "1"


INTERRUPTED = "interrupted; run the same command again to resume"
OS_HINTS = {
    errno.EROFS: "the file system is read-only: choose another --out",
    errno.ENOSPC: "the disk is full: free some space, then run the same command again to resume",
    errno.EDQUOT: "the disk quota is exceeded: free some space, then run the same command again to resume",
    errno.EACCES: "permission denied: fix the permissions or choose another --out",
    errno.EPERM: "operation not permitted: fix the permissions or choose another --out",
    errno.ENOTDIR: "a path component is a file where a folder is expected: choose another path",
    errno.EEXIST: "it exists already (a file where a folder is expected?): choose another path",
    errno.EISDIR: "it is a folder where a file is expected: choose another path",
    errno.ENOENT: "no such file or folder: check the path",
}


def os_error_line(e: OSError) -> str:
    """One line for an operating-system error: the file, what happened and what to do."""
    where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    hint = OS_HINTS.get(e.errno or -1, "check the path, the free space and the permissions")
    what = e.strerror or type(e).__name__
    return f"{where}: {what}; {hint}" if where else f"{what}; {hint}"


def error_line(e: BaseException) -> tuple[str, int]:
    """(message, exit status) of an error that ends a command."""
    import yaml

    if isinstance(e, KeyboardInterrupt):
        return INTERRUPTED, 130
    if isinstance(e, Pc2dError):
        return str(e), 2
    if isinstance(e, OSError):
        return os_error_line(e), 2
    if isinstance(e, yaml.YAMLError):
        return f"YAML syntax error: {' '.join(str(e).split())}; fix the file", 2
    if isinstance(e, MemoryError) or type(e).__name__ == "OutOfMemoryError":  # torch's CUDA OOM
        return ("out of memory: lower batch_size (or the number of points, views, threads), then run the same "
                "command again to resume"), 2
    return (f"unexpected {type(e).__name__}: {' '.join(str(e).split())[:300]} (a bug? run again with --debug "
            "and report the traceback)"), 1


def main(argv: list[str] | None = None) -> None:
    """Console entry point: every error ends as one line on stderr and exit status 2 (130 when interrupted);
    ``--debug`` or ``PC2D_DEBUG=1`` shows the traceback as well."""
    debug = os.environ.get("PC2D_DEBUG")
    try:
        status = app(args=argv, standalone_mode=False)
    except typer.Abort:
        typer.secho(INTERRUPTED, fg=typer.colors.RED, err=True)
        sys.exit(130)
    except TyperException as e:  # usage errors: click's own message and status
        e.show()
        sys.exit(getattr(e, "exit_code", 2))
    except (Exception, KeyboardInterrupt) as e:
        if os.environ.get("PC2D_DEBUG", "") not in ("", "0"):
            traceback.print_exc()
        message, status = error_line(e)
        typer.secho(f"error: {message}" if status != 130 else message, fg=typer.colors.RED, err=True)
        sys.exit(status)
    finally:
        _restore_env("PC2D_DEBUG", debug)
    if status == 130:  # typer turns Ctrl-C into this status
        typer.secho(INTERRUPTED, fg=typer.colors.RED, err=True)
    sys.exit(status if isinstance(status, int) else 0)


def _restore_env(name: str, value: str | None) -> None:
    """Undo ``--debug``'s setting when ``main`` is called in-process (tests, notebooks)."""
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


if __name__ == "__main__":
    main()
