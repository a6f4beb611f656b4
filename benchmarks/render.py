"""Renderer throughput: ms per view for 1M, 2M and 8M points at 512x256 and 1024x512, point size 1 and 2.

Worst case for the renderer: every point lies inside the view frustum (a wedge 2-60 m in front of the camera),
so culling removes nothing and every point reaches the scatter. A second, realistic scenario renders the toy
street (``tests/toy_scene.py``, 2M points at 3 cm spacing) from one camera of each pose family, whole and culled by
2 m cells (``pc2d.render.cull``, bit-identical renders; ``speedup_vs_whole``). Goal on the 2-core CPU: <= 60 ms per view for
2M points at 1024x512, point size 2. ``--quick`` runs only that size at point sizes 1 and 2.
Run: ``python benchmarks/render.py [--quick] [--device cuda]``.

Besides wall-clock ms at the harness's thread count, each CPU case records ``cpu_ms_1thread``: the process CPU
time of one view rendered with a single torch thread (best of the repeats). On a shared machine the wall time
of a 2-thread run is dominated by other processes (OpenMP threads wait for each other), while the one-thread
CPU time still measures the renderer's own work. The 1-minute load average at the start is recorded too.
``OMP_WAIT_POLICY`` defaults to PASSIVE here (recorded): on a loaded machine OpenMP's default spin-waiting
makes a 2-thread op wait for a descheduled peer (seen: 1 s instead of 40 ms per view); idle, it changes little.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads OpenMP

import numpy as np
from common import cpu_seconds_one_thread, parser, report, time_case


def frustum_points(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float32 points filling the 90 x 53 deg frustum of a camera at the origin looking along +x."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(2.0, 60.0, n)
    return np.stack([d, rng.uniform(-1, 1, n) * d, rng.uniform(-0.5, 0.5, n) * d], axis=1).astype(np.float32)


def street_cases(device: str, repeat: int) -> list[dict]:
    """2M-point toy street at 1024x512, point size 2, one view per pose family."""
    import sys
    from pathlib import Path

    import torch

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the toy street is a test fixture
    from toy_scene import toy_arrays
    from pc2d.render.cull import CellIndex, render_culled
    from pc2d.render.zbuffer import render
    from pc2d.views.placement import FAMILIES, PlacementConfig, sample_cameras

    arrays = toy_arrays(spacing=0.03)
    points = torch.from_numpy(arrays["points"]).to(device)
    cells = CellIndex(points, 2.0)  # what the PC2D datasets and the fusion render from (pc2d.render.cull)
    cases = []
    for family in FAMILIES:
        cam = sample_cameras(arrays["poses"], family, 1, PlacementConfig(), seed=0, scene="bench")[0]
        whole = None
        for name, fn in (("", lambda: render(points, cam, 2)),
                         ("/culled", lambda: render_culled(points, cells, cam, 2, 0.1, 100.0))):
            t = time_case(fn, repeat, device=device)
            cpu1 = 1000 * cpu_seconds_one_thread(fn, repeat) if device == "cpu" else None
            case = {"points": len(points), "width": cam.width, "height": cam.height, "point_size": 2,
                    "device": device, "scenario": f"street/{family}{name}", "ms_per_view": 1000 * t["median_s"],
                    "min_ms": 1000 * t["min_s"], "max_ms": 1000 * t["max_s"], "cpu_ms_1thread": cpu1,
                    "coverage": fn().coverage(), **{k: v for k, v in t.items() if k.startswith("peak")}}
            whole = whole or case
            if name:
                case["speedup_vs_whole"] = whole["ms_per_view"] / case["ms_per_view"]
            cases.append(case)
    return cases


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    import torch

    from pc2d.render.zbuffer import render
    from pc2d.views.camera import Camera, look_at, pinhole

    sizes = [2_000_000] if args.quick else [1_000_000, 2_000_000, 8_000_000]
    resolutions = [(1024, 512)] if args.quick else [(512, 256), (1024, 512)]
    repeat = args.repeat or (7 if args.quick else 5)
    load = os.getloadavg()[0]
    cases = []
    for n in sizes:
        points = torch.from_numpy(frustum_points(n)).to(args.device)
        for w, h in resolutions:
            cam = Camera(pinhole(w, h, 90.0), look_at([0, 0, 0], [1, 0, 0], [0, 0, 1]), w, h)
            for ps in (1, 2):
                t = time_case(lambda: render(points, cam, ps), repeat, device=args.device)
                cov = render(points, cam, ps).coverage()
                cpu1 = 1000 * cpu_seconds_one_thread(lambda: render(points, cam, ps), repeat) if args.device == "cpu" else None
                cases.append({"points": n, "width": w, "height": h, "point_size": ps, "device": args.device,
                              "scenario": "frustum",
                              "ms_per_view": 1000 * t["median_s"], "min_ms": 1000 * t["min_s"],
                              "max_ms": 1000 * t["max_s"], "cpu_ms_1thread": cpu1, "coverage": cov,
                              **{k: v for k, v in t.items() if k.startswith("peak")}})
        del points
    cases += street_cases(args.device, repeat)
    report("render", {"quick": args.quick, "repeat": repeat, "device": args.device,
                      "scene": "all points inside the frustum, depth 2-60 m", "goal_ms": 60.0, "load_average_1min": load,
                      "omp_wait_policy": os.environ["OMP_WAIT_POLICY"]}, cases, args.out)


if __name__ == "__main__":
    main()
