"""Resumable multi-stage experiments: each stage writes a marker when it finishes, and a re-run skips it.

A stage is a named function ``fn(ctx) -> dict`` that reads earlier stages' artifacts from ``ctx.out`` and writes
its own under ``ctx.out / <stage name>``. Its returned dict (numbers, paths), its wall time, its CPU time (all
threads of this process and of its DataLoader workers: machines differ in speed, and CPU seconds say how much
work a stage is) and when it started and finished go into ``<out>/<stage>/stage.json``; that file is the
"finished" marker, written atomically after the stage succeeded.

``pipeline.parallel`` runs stages whose ``needs`` have finished side by side, each in a fresh process with its
output in ``<out>/<stage>/log.txt``: a stage depends on its config and the files of earlier stages alone, so its
results are bit-identical to a sequential run's (tested).
"""

from __future__ import annotations

import json
import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from pc2d.io import write_json

console = Console(stderr=True)


@dataclass
class Context:
    """What every stage sees: the experiment config, the output folder, the device, and earlier stage results."""

    cfg: Any
    out: Path
    device: str = "cpu"
    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)  # wall seconds per stage
    cpu_timings: dict[str, float] = field(default_factory=dict)  # CPU seconds per stage
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)  # (start, end) per stage, epoch s
    force: frozenset[str] = frozenset()  # stages re-run on purpose: their outputs may be replaced

    def __post_init__(self) -> None:
        # absolute, so that the paths stage records keep (checkpoints, label trees) hold from any working folder
        self.out = Path(self.out).resolve()

    def forced(self, stage: str) -> bool:
        """Whether ``stage`` runs with ``--force`` (its stage packages then replace what it wrote before)."""
        return stage in self.force

    def stage_dir(self, name: str) -> Path:
        d = self.out / name
        d.mkdir(parents=True, exist_ok=True)
        return d


@dataclass(frozen=True)
class Stage:
    """One step of an experiment. ``needs``: the stages whose outputs it reads (those not run are ignored);
    None means every stage before it, the safe default for chains that never run side by side. ``cores``: 1 for
    a stage whose work keeps one core busy, None for one that uses the whole machine (``pipeline.parallel``)."""

    name: str
    fn: Callable[[Context], dict[str, Any]]
    help: str = ""
    needs: tuple[str, ...] | None = None
    cores: int | None = None


@dataclass(frozen=True)
class Record:
    """What a finished stage leaves in its ``stage.json``: its result, wall and CPU seconds, start and end."""

    result: dict[str, Any]
    seconds: float
    cpu_seconds: float
    started: float  # seconds since the epoch
    finished: float


def cpu_seconds() -> float:
    """CPU seconds of this process (all threads) and of its finished children (DataLoader workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def marker(out: Path, name: str) -> Path:
    return out / name / "stage.json"


def log_path(out: Path, name: str) -> Path:
    """Where a stage run side by side with others writes its console output."""
    return out / name / "log.txt"


def timed(fn: Callable[[Context], dict[str, Any]], ctx: Context) -> Record:
    """Run one stage function and measure it."""
    started, t0, c0 = time.time(), time.perf_counter(), cpu_seconds()
    result = fn(ctx) or {}
    return Record(result, time.perf_counter() - t0, cpu_seconds() - c0, started, time.time())


def busy_seconds(intervals: Sequence[tuple[float, float]]) -> float:
    """Seconds during which at least one of the (start, end) intervals ran: a run's wall time when its stages
    overlap, without the pauses between the calls of a resumed run."""
    total, reach = 0.0, float("-inf")
    for a, b in sorted(intervals):
        if b > reach:
            total += b - max(a, reach)
            reach = b
    return total


def _keep(ctx: Context, name: str, rec: Record) -> None:
    ctx.results[name] = rec.result
    ctx.timings[name] = rec.seconds
    ctx.cpu_timings[name] = rec.cpu_seconds
    if rec.finished:  # a marker of an older pc2d has no start and end
        ctx.intervals[name] = (rec.started, rec.finished)


def finish_stage(ctx: Context, name: str, rec: Record) -> None:
    """Keep a stage's record in ``ctx`` and write its marker."""
    _keep(ctx, name, rec)
    write_json(marker(ctx.out, name), {"stage": name, "seconds": rec.seconds, "cpu_seconds": rec.cpu_seconds,
                                       "started": rec.started, "finished": rec.finished, "result": rec.result})
    console.print(f"[green]{name} done in {rec.seconds:.1f} s ({rec.cpu_seconds:.0f} s of CPU)[/green]",
                  soft_wrap=True)


def _load(ctx: Context, name: str) -> None:
    r = json.loads(marker(ctx.out, name).read_text())
    seconds = float(r.get("seconds", 0.0))
    finished = float(r.get("finished", 0.0))
    _keep(ctx, name, Record(r.get("result", {}), seconds, float(r.get("cpu_seconds", 0.0)),
                            float(r.get("started", finished - seconds)), finished))


def skip_finished(stages: Sequence[Stage], ctx: Context, force: Sequence[str] = ()) -> list[Stage]:
    """Load the records of the finished stages (unless named in ``force``) into ``ctx``; the others, in order."""
    ctx.force = frozenset(force)
    todo = []
    for i, stage in enumerate(stages, 1):
        if marker(ctx.out, stage.name).exists() and stage.name not in force:
            _load(ctx, stage.name)
            console.print(f"[dim][{i}/{len(stages)}] {stage.name}: finished earlier, skipped[/dim]")
        else:
            todo.append(stage)
    return todo


def run_stages(stages: Sequence[Stage], ctx: Context, force: Sequence[str] = ()) -> Context:
    """Run ``stages`` in order, skipping the finished ones (unless named in ``force``); ``pipeline.parallel``
    runs them side by side."""
    for stage in skip_finished(stages, ctx, force):
        console.rule(f"[bold][{stages.index(stage) + 1}/{len(stages)}] {stage.name}[/bold] {stage.help}")
        finish_stage(ctx, stage.name, timed(stage.fn, ctx))
    return ctx
