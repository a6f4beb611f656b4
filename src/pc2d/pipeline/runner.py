"""Resumable multi-stage experiments: each stage writes a marker when it finishes, and a re-run skips it.

A stage is a named function ``fn(ctx) -> dict`` that reads earlier stages' artifacts from ``ctx.out`` and writes
its own under ``ctx.out / <stage name>``. Its returned dict (numbers, paths), its wall time and its CPU time (all
threads of this process and of its DataLoader workers: machines differ in speed, and CPU seconds say how much
work a stage is) go into
``<out>/<stage>/stage.json``; that file is the "finished" marker, written atomically after the stage succeeded.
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
    """One step of an experiment."""

    name: str
    fn: Callable[[Context], dict[str, Any]]
    help: str = ""


def cpu_seconds() -> float:
    """CPU seconds of this process (all threads) and of its finished children (DataLoader workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def marker(out: Path, name: str) -> Path:
    return out / name / "stage.json"


def run_stages(stages: Sequence[Stage], ctx: Context, force: Sequence[str] = ()) -> Context:
    """Run ``stages`` in order, skipping the finished ones (unless named in ``force``)."""
    ctx.force = frozenset(force)
    for i, stage in enumerate(stages, 1):
        m = marker(ctx.out, stage.name)
        if m.exists() and stage.name not in force:
            record = json.loads(m.read_text())
            ctx.results[stage.name] = record.get("result", {})
            ctx.timings[stage.name] = float(record.get("seconds", 0.0))
            ctx.cpu_timings[stage.name] = float(record.get("cpu_seconds", 0.0))
            console.print(f"[dim][{i}/{len(stages)}] {stage.name}: finished earlier, skipped[/dim]")
            continue
        console.rule(f"[bold][{i}/{len(stages)}] {stage.name}[/bold] {stage.help}")
        t0, c0 = time.perf_counter(), cpu_seconds()
        result = stage.fn(ctx) or {}
        seconds, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        ctx.results[stage.name] = result
        ctx.timings[stage.name] = seconds
        ctx.cpu_timings[stage.name] = cpu
        write_json(m, {"stage": stage.name, "seconds": seconds, "cpu_seconds": cpu, "result": result})
        console.print(f"[green]{stage.name} done in {seconds:.1f} s ({cpu:.0f} s of CPU)[/green]")
    return ctx
