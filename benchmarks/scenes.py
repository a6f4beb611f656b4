"""Scene preparation speed and memory: a 60-scan SemanticKITTI-format scene, and a 10M-point scene.

Goals (issue 4): a 60-scan scene of the synthetic world's ``demo`` preset prepared in <= 30 s (case
``world_demo_60``: ``pc2d simulate --format semantickitti --preset demo``, sequence 00, 60 scans); a 10M-point
scene within 4 GB peak RSS. The ``canyon_*`` cases use a SemanticKITTI-format sequence written by this script
(a ray-cast street canyon: ground, two facades, end walls; 64 beams x 1875 azimuths = 120k points per scan, the
size of a real HDL-64 scan), so that they run without the simulator. Each case runs in its own process so that
its peak RSS is its own; dataset writing is not timed. All cases use the ``demo`` preset of configs/scenes.

    python benchmarks/scenes.py [--quick]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import common

CASES = {  # name: (scans, beams, azimuth steps, scans per scene); beams = 0: the synthetic world
    "world_demo_60": (60, 0, 0, 60),
    "canyon_60x120k": (60, 64, 1875, 60),
    "canyon_10M": (60, 64, 2605, 60),
    "quick_20x30k": (20, 32, 940, 20),
}


def street_scan(position: np.ndarray, beams: int, steps: int, rng: np.random.Generator) -> np.ndarray:
    """Ray-cast one HDL-64-like scan of a street canyon (ground z=-1.73, facades y=+-12, walls x=-150/+250)."""
    elev = np.deg2rad(np.linspace(2.0, -24.8, beams))
    azim = np.linspace(-np.pi, np.pi, steps, endpoint=False)
    e, a = np.meshgrid(elev, azim, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.stack([np.where(d[:, 2] < 0, -1.73 / d[:, 2], np.inf),
                      np.where(d[:, 1] != 0, (np.sign(d[:, 1]) * 12.0 - position[1]) / d[:, 1], np.inf),
                      np.where(d[:, 0] > 0, (250.0 - position[0]) / d[:, 0], (-150.0 - position[0]) / d[:, 0])], 1)
    t = np.where(t > 0, t, np.inf)
    r = t.min(axis=1) + rng.normal(0, 0.01, len(d))
    hit = t.argmin(axis=1)
    xyz = d * r[:, None]
    remission = np.clip(np.where(hit == 0, 0.25, 0.55) + rng.normal(0, 0.1, len(d)), 0, 1)
    return np.c_[xyz, remission].astype(np.float32), np.where(hit == 0, 40, 50).astype(np.uint32)


def write_world(root: Path, scans: int) -> None:
    """Sequence 00 of the synthetic world's SemanticKITTI-format demo preset, cut to ``scans`` scans."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    simulate(load_sim_config("semantickitti", "demo", ['sequences=["00"]', f"num_scans={scans}"]), root,
             progress=False)


def write_dataset(root: Path, scans: int, beams: int, steps: int) -> None:
    """A one-sequence SemanticKITTI-format dataset of the street canyon, the ego driving 1 m per scan."""
    from pc2d.datasets import semantickitti as sk

    if beams == 0:
        return write_world(root, scans)
    rng = np.random.default_rng(0)
    d = root / "sequences" / "00"
    poses = np.tile(np.eye(4), (scans, 1, 1))
    tr = np.array([[0, -1, 0, 0], [0, 0, -1, -0.08], [1, 0, 0, -0.27], [0, 0, 0, 1.0]])
    for i in range(scans):
        poses[i, :3, 3] = [1.0 * i, 0.5 * np.sin(i / 10), 0.0]
        pts, lab = street_scan(poses[i, :3, 3], beams, steps, rng)
        sk.write_points(d / "velodyne" / f"{i:06d}.bin", pts)
        sk.write_labels(d / "labels" / f"{i:06d}.label", lab)
    sk.write_poses(d / "poses.txt", sk.lidar_to_camera_poses(poses, tr))
    sk.write_calib(d / "calib.txt", {"P2": np.eye(4)[:3], "Tr": tr})


def run_case(name: str, repeat: int) -> dict:
    """Write the case's dataset, then time `prepare` (the demo preset) from scratch ``repeat`` times."""
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    scans, beams, steps, per_scene = CASES[name]
    tmp = Path(tempfile.mkdtemp(prefix="pc2d-bench-scenes-"))
    try:
        write_dataset(tmp / "data", scans, beams, steps)
        cfg = load_config(PrepareConfig, ["demo", {"dataset": "semantickitti", "root": str(tmp / "data"),
                                                    "out": str(tmp / "out"), "scans_per_scene": per_scene}],
                          group="scenes")

        def once() -> None:
            shutil.rmtree(tmp / "out", ignore_errors=True)
            prepare_dataset(cfg, progress=False)

        stats = common.time_case(once, repeat=repeat, warmup=0)
        meta = json.loads(next((tmp / "out").glob("*/meta.json")).read_text())
        return {"case": name, "scans": scans, "points": meta["num_points"],
                "points_per_s": meta["num_points"] / stats["median_s"], **stats}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    p = common.parser(__doc__.splitlines()[0])
    p.add_argument("--case", help="run one case in this process and print its JSON (used by the driver)")
    args = p.parse_args()
    if args.case:
        print("RESULT " + json.dumps(run_case(args.case, args.repeat or 1)))
        return
    names = ["quick_20x30k"] if args.quick else ["world_demo_60", "canyon_60x120k", "canyon_10M"]
    cases = []
    load_before = os.getloadavg()[0]  # the machine is shared: a busy one slows every case down
    for name in names:
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, __file__, "--case", name, "--repeat", str(args.repeat or 1)],
                             check=True, capture_output=True, text=True).stdout
        case = json.loads(next(line[7:] for line in out.splitlines() if line.startswith("RESULT ")))
        case["process_s"] = time.perf_counter() - t0
        cases.append(case)
    goals = {"world_demo_60": ("median_s", 30.0), "canyon_60x120k": ("median_s", 30.0),
             "canyon_10M": ("peak_rss_mb", 4096.0)}
    for c in cases:
        if c["case"] in goals:
            key, limit = goals[c["case"]]
            c["goal"] = f"{key} <= {limit:g}"
            c["meets_goal"] = bool(c[key] <= limit)
    params = {"preset": "demo", "quick": args.quick, "cases": {n: CASES[n] for n in names},
              "load_average_1min_before": load_before, "load_average_1min_after": os.getloadavg()[0]}
    common.report("scenes", params, cases, args.out)


if __name__ == "__main__":
    main()
