"""KISS-ICP poses of scan folders (``pc2d poses``) against the synthetic world's true poses: speed, memory, error.

Each case simulates a SemanticKITTI-format sequence (not timed), reads its ``velodyne`` folder as a scan folder
and estimates the poses with ``pc2d.datasets.odometry.estimate_poses`` (KISS-ICP defaults: max range 100 m,
voxel 1 m, no deskewing), with the ground left out of registration (``drop``, the default) or kept (``keep``,
KISS-ICP's own pipeline). Reported per case: median/min/max seconds and peak RSS (each case in its own
process), the translation drift in % and the rotation error in deg/100 m (KITTI's segment errors, on segments
of 5, 10 and 20 m because the sequences are short) and the share of all scan points that the estimated poses
put within 5 cm of where the true poses put them.

    python benchmarks/poses.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import common

# name: (sim preset, scans, azimuth steps (0 = the preset's), sequence, ground)
CASES = {
    "tiny_12_drop": ("tiny", 12, 0, "00", "drop"),
    "tiny_12_keep": ("tiny", 12, 0, "00", "keep"),
    "demo_30_drop": ("demo", 30, 0, "00", "drop"),
    "demo_80_s00_drop": ("demo", 80, 0, "00", "drop"),
    "demo_80_s00_keep": ("demo", 80, 0, "00", "keep"),
    "demo_80_s01_drop": ("demo", 80, 0, "01", "drop"),
    "hdl64_2048_60_drop": ("demo", 60, 2048, "00", "drop"),
}
QUICK = ("tiny_12_drop", "tiny_12_keep", "demo_30_drop")


def simulate(root: Path, preset: str, scans: int, steps: int, seq: str) -> None:
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate as write

    overrides = [f'sequences=["{seq}"]', f"num_scans={scans}", "camera.enabled=false"]
    write(load_sim_config("semantickitti", preset, overrides + ([f"lidar.azimuth_steps={steps}"] if steps else [])),
          root, progress=False)


def run_case(root: Path, seq: str, ground: str, repeat: int) -> dict:
    """Time the estimate in this process; errors against the true poses."""
    from pc2d.datasets import folder
    from pc2d.datasets import semantickitti as sk
    from pc2d.datasets.odometry import drift, estimate_poses, path_lengths, registered_share
    from pc2d.scenes.geometry import relative_poses

    scans = folder.Sequence(root / "sequences" / seq / "velodyne", intensity_range=1.0)
    true = relative_poses(sk.Sequence(root, seq).lidar_poses)
    out: dict = {}
    timing = common.time_case(lambda: out.update(est=estimate_poses(scans, ground=ground, progress=False)),
                              repeat, warmup=0)
    est = out["est"]
    err = drift(est, true)
    return {**timing, "scans": scans.num_scans, "path_m": float(path_lengths(true)[-1]),
            "points_per_scan": int(scans.points(0).shape[0]),
            "translation_pct": err["translation_pct"], "rotation_deg_per_100m": err["rotation_deg_per_100m"],
            "end_error_m": float(((est[-1, :3, 3] - true[-1, :3, 3]) ** 2).sum() ** 0.5),
            "within_5cm": registered_share(scans, est, true, 0.05)}


def main() -> None:
    p = common.parser(__doc__.splitlines()[0])
    p.add_argument("--case-root", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--case", help=argparse.SUPPRESS)
    args = p.parse_args()
    repeat = args.repeat or (2 if args.quick else 3)
    if args.case:  # the child process of one case
        _, _, _, seq, ground = CASES[args.case]
        print(json.dumps(run_case(args.case_root, seq, ground, repeat)))
        return
    names = QUICK if args.quick else list(CASES)
    cases = []
    for name in names:
        preset, scans, steps, seq, ground = CASES[name]
        tmp = Path(tempfile.mkdtemp(prefix="pc2d-bench-poses-"))
        try:
            simulate(tmp, preset, scans, steps, seq)
            child = subprocess.run([sys.executable, __file__, "--case", name, "--case-root", str(tmp),
                                    "--repeat", str(repeat)], capture_output=True, text=True, check=True)
            cases.append({"case": name, "ground": ground, **json.loads(child.stdout.splitlines()[-1])})
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    params = {"quick": args.quick, "repeat": repeat, "kiss_icp": kiss_version(), "max_range_m": 100.0,
              "voxel_m": 1.0, "deskew": False, "ground_clearance_m": 1.0, "segments_m": [5, 10, 20],
              "tolerance_m": 0.05, "cases": {n: dict(zip(("preset", "scans", "azimuth_steps", "sequence",
                                                          "ground"), CASES[n])) for n in names}}
    common.report("poses", params, cases, args.out)


def kiss_version() -> str:
    from importlib.metadata import version

    return version("kiss-icp")


if __name__ == "__main__":
    main()
