"""Stages side by side (``jobs > 1``): up to ``jobs`` stages whose needs have finished, each in a fresh process.

Which stages share the machine: a stage that keeps every core busy (``Stage.cores`` None: the 2D training, the
rendering) runs beside no other stage at normal priority, since a multi-threaded torch stage stalls whenever
another process takes one of its threads' cores; a one-core stage (the 3D trainings: spconv's loop runs on one
thread) runs beside another one-core stage, or beside a whole-machine stage at the lowest CPU priority
(``nice 19``), where it takes only the cycles the other leaves idle. Whole-machine stages start first.

A fresh (spawned) process per stage means that a stage starts from its config and the files of earlier stages
alone, never from state another stage left in the process, so its outputs are those of a sequential run. Its
console output goes to ``<out>/<stage>/log.txt``; the terminal shows which stages run, for how long, and each
one's latest progress line. A stage that fails lets the others finish (their work is kept for the re-run), and
its error is raised after them with the end of its log.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from rich.table import Table

from pc2d.errors import ConfigError
from pc2d.pipeline.runner import Context, Record, Stage, console, finish_stage, log_path, skip_finished, timed


def _in_child(fn: Callable[[Context], dict[str, Any]], ctx: Context, log: Path, low_priority: bool) -> Record:
    """Run a stage in this fresh process with stdout and stderr (of C code and DataLoader workers too) appended
    to ``log`` (an interrupted attempt's output stays above), its own processes (DataLoader workers) started as
    the platform starts them, as in a sequential run (a spawned process would otherwise spawn them too, which
    needs picklable datasets)."""
    multiprocessing.set_start_method(None, force=True)
    if low_priority:
        os.nice(19)
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a", buffering=1) as f:
        f.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')}: started{' at low priority' if low_priority else ''}\n")
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            return timed(fn, ctx)
        except BaseException:  # the traceback in the log, whose end the parent prints; then the parent re-raises
            traceback.print_exc()
            sys.stderr.flush()
            raise


def needs_of(stage: Stage, stages: Sequence[Stage]) -> list[str]:
    """The stages ``stage`` waits for among ``stages``: its declared needs, or every stage before it."""
    names = [s.name for s in stages]
    before = names[:names.index(stage.name)]
    if stage.needs is None:
        return before
    late = [n for n in stage.needs if n in names and n not in before]
    if late:
        raise ConfigError(f"stage {stage.name} needs {late}, which come after it in the stage list")
    return [n for n in stage.needs if n in names]


def _log_lines(log: Path, nbytes: int) -> list[str]:
    """The non-empty lines of the last ``nbytes`` of a log, a progress bar's every state a line of its own (tqdm
    ends its updates with a carriage return); none when the log cannot be read."""
    try:
        with open(log, "rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - nbytes))
            tail = f.read().decode("utf-8", "replace")
    except OSError:
        return []
    return [x for x in re.split(r"[\r\n]+", tail) if x.strip()]


def last_line(log: Path, width: int = 80) -> str:
    """The latest line of a log (a progress bar's latest state)."""
    lines = _log_lines(log, 4096)
    return lines[-1].strip()[:width] if lines else ""


def _table(running: dict[Future, tuple[Stage, float, bool]], out: Path) -> Table:
    table = Table(title="running side by side", expand=False)
    for column in ("stage", "elapsed", "progress"):
        table.add_column(column)
    for stage, t0, low in running.values():
        table.add_row(stage.name + (" (low priority)" if low else ""), f"{time.time() - t0:.0f} s",
                      last_line(log_path(out, stage.name)))
    return table


@contextlib.contextmanager
def _live(enabled: bool) -> Iterator[Callable[[Table], None]]:
    """A live status table on a terminal; nothing elsewhere (logs, CI), where the start and end lines suffice."""
    if not enabled:
        yield lambda table: None
        return
    from rich.live import Live

    with Live(console=console, refresh_per_second=2, transient=True) as live:
        yield live.update


def _admit(ready: Sequence[Stage], running: Sequence[tuple[Stage, bool]], jobs: int) -> list[tuple[Stage, bool]]:
    """Which ready stages start now, each with whether it runs at low priority (see the module's docstring)."""
    running = list(running)
    started = []
    for stage in sorted(ready, key=lambda s: s.cores is not None):  # whole-machine stages first, else in order
        if len(running) >= jobs:
            break
        normal = [s for s, low in running if not low]
        if stage.cores is None and normal:
            continue
        low = any(s.cores is None for s in normal)
        running.append((stage, low))
        started.append((stage, low))
    return started


def run_side_by_side(stages: Sequence[Stage], ctx: Context, force: Sequence[str] = (), jobs: int = 2) -> Context:
    """Run ``stages``, up to ``jobs`` at once, each as soon as its needs have finished, skipping the finished ones
    (unless named in ``force``)."""
    todo = skip_finished(stages, ctx, force)
    waits = {s.name: needs_of(s, stages) for s in todo}
    pending, running = list(todo), {}
    error: BaseException | None = None
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp_context=spawn, max_tasks_per_child=1) as pool, \
            _live(console.is_terminal) as show:
        while pending or running:
            ready = [s for s in pending if all(n in ctx.results for n in waits[s.name])]
            for stage, low in _admit(ready, [(s, low) for s, _, low in running.values()], jobs) \
                    if error is None else []:
                pending.remove(stage)
                log = log_path(ctx.out, stage.name)
                console.print(f"[bold][{stages.index(stage) + 1}/{len(stages)}] {stage.name}[/bold] started"
                              f"{' at low priority' if low else ''}: {stage.help} (log: {log})", soft_wrap=True)
                running[pool.submit(_in_child, stage.fn, ctx, log, low)] = (stage, time.time(), low)
            if not running:
                if error is not None:
                    break
                raise ConfigError(f"stages {[s.name for s in pending]} wait for stages that never ran")
            done, _ = wait(running, timeout=1.0, return_when=FIRST_COMPLETED)
            show(_table(running, ctx.out))
            for future in done:
                stage, _, _ = running.pop(future)
                try:
                    finish_stage(ctx, stage.name, future.result())
                except BaseException as e:  # noqa: BLE001 - re-raised once the others have finished
                    log = log_path(ctx.out, stage.name)
                    console.print(f"[red]{stage.name} failed; the end of {log}:[/red]")
                    console.print("\n".join(_log_lines(log, 1 << 16)[-15:]), markup=False, highlight=False)
                    error = error or e
    if error is not None:
        raise error
    return ctx
