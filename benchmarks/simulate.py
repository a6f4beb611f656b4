"""Time of ``pc2d simulate`` per format for the tiny (tests) and demo presets (goal: demo <= 60 s on 2 cores).

    python benchmarks/simulate.py [--quick]

``--quick`` times the tiny presets and one demo sequence per format (``full_preset_s`` scales it to the whole
demo). ``cpu_s`` is the process CPU time per run (all threads): on a machine shared with other jobs the wall
time grows with the load average (recorded in the parameters) while the CPU time does not.
"""

from __future__ import annotations

import itertools
import os
import shutil
import time
import tempfile
from pathlib import Path

from common import parser, report, time_case


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    work = Path(tempfile.mkdtemp(prefix="pc2d-bench-sim-"))
    counter = itertools.count()
    cases = []
    try:
        for preset, fmt in itertools.product(("tiny", "demo"), ("semantickitti", "nuscenes", "synlidar")):
            cfg = load_sim_config(fmt, preset)
            full_sequences = len(cfg.sequences)
            if args.quick and preset == "demo":
                cfg.sequences = cfg.sequences[:1]
            last: list[Path] = []
            cpu: list[float] = []

            def run() -> None:
                out = work / f"run{next(counter)}"
                c0 = time.process_time()
                simulate(cfg, out, progress=False)
                cpu.append(time.process_time() - c0)
                last.append(out)

            repeat = args.repeat or (3 if preset == "tiny" else 1)
            timing = time_case(run, repeat=repeat, warmup=1 if preset == "tiny" else 0)
            files = [p for p in last[-1].rglob("*") if p.is_file()]
            scans = len(cfg.sequences) * cfg.num_scans
            points = sum(p.stat().st_size for p in files if p.name.endswith((".bin",)) and "lidarseg" not in str(p))
            bytes_per_point = 20 if fmt == "nuscenes" else 16
            case = {"format": fmt, "preset": preset, "sequences": len(cfg.sequences), "scans": scans,
                    "points_per_scan": round(points / bytes_per_point / scans), "mb_written":
                    round(sum(p.stat().st_size for p in files) / 2**20, 1), **timing, "cpu_s": min(cpu),
                    "s_per_scan": timing["median_s"] / scans,
                    "full_preset_s": timing["median_s"] * full_sequences / len(cfg.sequences),
                    "full_preset_cpu_s": min(cpu) * full_sequences / len(cfg.sequences)}
            cases.append(case)
            for p in work.iterdir():
                shutil.rmtree(p, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report("simulate", {"quick": args.quick, "load_average_1min_at_end": os.getloadavg()[0]}, cases, args.out)


if __name__ == "__main__":
    main()
