"""Errors that reach the user: each names the file (or object) and the problem, never a numpy traceback."""

from __future__ import annotations

from pathlib import Path


class Pc2dError(Exception):
    """Base of every error pc2d raises on purpose; the CLI prints it without a traceback."""


class DataError(Pc2dError, ValueError):
    """Bad input data: names the offending file and says what is wrong with it."""

    def __init__(self, path: str | Path | None, problem: str):
        self.path = None if path is None else Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path is not None else problem)

    def __reduce__(self):  # type: ignore[no-untyped-def]
        """Rebuilt from (path, problem): a stage run in its own process raises it again in the parent."""
        return type(self), (self.path, self.problem)


class ConfigError(Pc2dError, ValueError):
    """A configuration key or value that does not fit the schema."""


class MissingDependencyError(Pc2dError, ImportError):
    """An optional heavy backend (CUDA, spconv, ...) is needed for a feature but is not installed."""


def warn(path: str | Path | None, problem: str) -> None:
    """One ``warning: <file>: <problem>`` line on stderr: for inputs that are skipped rather than refused."""
    import sys

    print(f"warning: {path}: {problem}" if path is not None else f"warning: {problem}", file=sys.stderr)
