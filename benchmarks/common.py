"""Shared harness of the benchmarks: timing with median/min/max, peak memory, the table and the JSON record.

Each benchmark script builds its cases and calls ``run_cases``; results go to ``benchmarks/results/<name>.json``
with the machine, the parameters and, per case, median/min/max seconds and peak memory (CPU RSS growth measured
with tracemalloc-free ``resource`` high-water mark, plus CUDA peak where a GPU runs the case).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"
# what the stage times of a multi-seed run mean (demo, rare): on 2 cores beside eight other jobs, the demo's wall
# times were several times those of a run alone, and its CPU seconds moved both ways (2D training 347 s against
# 271 s alone; simulate 114 s against 175 s, whose threads run side by side only on free cores)
TIMING_NOTE = ("wall and CPU seconds both change with other jobs' load on a shared machine: time a run alone "
               "(e.g. one seed) for the time a user waits")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))


def parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the flags every benchmark has (--quick, --device, --repeat, --out)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="a short run (fewer and smaller cases)")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--repeat", type=int, default=None, help="timed repetitions per case")
    p.add_argument("--out", type=Path, default=None, help="result JSON (default benchmarks/results/<name>.json)")
    return p


def machine() -> dict[str, Any]:
    """What ran the benchmark."""
    import torch

    info: dict[str, Any] = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        **cpu_model(),
    }
    if torch.cuda.is_available():
        info["cuda_device"] = torch.cuda.get_device_name(0)
    return info


def cpu_model() -> dict[str, Any]:
    """The CPU's name and vector extensions (Linux): results move by a few mIoU and timings by more from one CPU
    to another, so a figure says which one gave it."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {}
    fields = {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in text.splitlines() if ":" in line)}
    flags = set(fields.get("flags", "").split())
    return {"cpu": fields.get("model name", ""),
            "cpu_vector_extensions": [f for f in ("avx2", "avx512f", "avx512_bf16", "amx_bf16") if f in flags]}


def _rss_peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def time_case(fn: Callable[[], Any], repeat: int, warmup: int = 1, device: str = "cpu") -> dict[str, float]:
    """Time ``fn`` ``repeat`` times after ``warmup`` calls; seconds and peak memory in MB."""
    import torch

    cuda = device.startswith("cuda")
    for _ in range(warmup):
        fn()
    if cuda:
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        if cuda:
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    out = {
        "median_s": statistics.median(times),
        "min_s": min(times),
        "max_s": max(times),
        "repeat": repeat,
        "peak_rss_mb": _rss_peak_mb(),
    }
    if cuda:
        out["peak_cuda_mb"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def cpu_seconds_one_thread(fn: Callable[[], Any], repeat: int) -> float:
    """Best process CPU time (s) of ``fn`` with one torch thread: a figure that other processes' load on a
    shared machine barely moves, unlike wall time."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        fn()
        best = float("inf")
        for _ in range(repeat):
            t0 = time.process_time()
            fn()
            best = min(best, time.process_time() - t0)
    finally:
        torch.set_num_threads(threads)
    return best


def report(name: str, params: dict[str, Any], cases: list[dict[str, Any]], out: Path | None = None) -> Path:
    """Print the cases as a table and write the JSON record; returns its path."""
    keys = list(dict.fromkeys(k for c in cases for k in c))
    widths = {k: max(len(k), *(len(_fmt(c.get(k))) for c in cases)) for k in keys}
    print(" | ".join(k.ljust(widths[k]) for k in keys))
    print("-+-".join("-" * widths[k] for k in keys))
    for c in cases:
        print(" | ".join(_fmt(c.get(k)).ljust(widths[k]) for k in keys))
    path = out or RESULTS / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"benchmark": name, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": machine(),
              "parameters": params, "cases": cases}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, path)
    print(f"wrote {path}")
    return path


def report_variants(name: str, params: dict[str, Any], cases: list[dict[str, Any]],
                    per_variant: dict[str, list[float]], reference: str, key: str, out: Path | None = None) -> Path:
    """``report`` the cases of a settings benchmark, then add and print per variant the mean ± std of its scores
    over the seeds and, under ``key``, its per-seed difference from the ``reference`` variant."""
    from pc2d.pipeline.seeds import stats

    base = per_variant[reference]
    summary = {v: {**stats(x), key: stats([round(a - b, 2) for a, b in zip(x, base)])} for v, x in per_variant.items()}
    path = report(name, params, cases, out)
    record = json.loads(path.read_text())
    record["summary"] = summary
    path.write_text(json.dumps(record, indent=2) + "\n")
    for v, s in summary.items():
        d = s[key]
        print(f"{v:<42} {s['mean']:5.1f} ± {s['std']:4.1f}   {key.replace('_', ' ')} {d['mean']:+5.1f} ± "
              f"{d['std']:4.1f} {d['values']}")
    return path


def stage_cases(agg: dict[str, Any]) -> list[dict[str, Any]]:
    """One case per stage (and the total) of a multi-seed aggregate (``pc2d.pipeline.seeds.timing_stats``): median,
    min and max wall seconds over the seeds, mean CPU seconds, and this process's peak memory with its children's."""
    peak_mb = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    walls = {**agg["timings_s"], "total": agg["total_wall_s"]}
    cpus = {**agg["cpu_s"], "total": agg["total_cpu_s"]}
    return [{"case": stage, "median_s": st["median"], "min_s": st["min"], "max_s": st["max"],
             "cpu_mean_s": cpus.get(stage, {}).get("mean"), "peak_rss_mb": peak_mb / 1024.0}
            for stage, st in walls.items()]


def link_stages(run: Path, folder: Path, names: tuple[str, ...]) -> None:
    """Link a finished run's stage folders (names may be nested, ``method/pretrain``) into a variant's folder:
    the stage runner then skips them as finished."""
    for name in names:
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if not target.exists():
            target.symlink_to((run / name).resolve(), target_is_directory=True)


def slug(name: str) -> str:
    """A case's folder name: lower-case letters and digits, runs of anything else as one underscore."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)
