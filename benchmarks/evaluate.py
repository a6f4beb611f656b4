"""Native-format I/O and evaluation throughput: reading scans and labels, label mapping, the confusion matrix.

SemanticKITTI seq 08 has 4071 scans of about 120k points; evaluating it must be I/O-bound, not Python-bound.
Cases: one 120k-point scan read (``.bin`` + ``.label``), its raw -> common10 lookup, one confusion-matrix update,
and ``evaluate`` end to end over a written sequence (reported also as scans per second).

    python benchmarks/evaluate.py [--quick]
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

import common


def write_sequence(root: Path, pred: Path, scans: int, points: int) -> None:
    """A labelled SemanticKITTI-format sequence 08 plus a prediction tree (labels with 20% noise)."""
    from pc2d.datasets import semantickitti as sk
    from pc2d.taxonomy import get_raw_system

    rng = np.random.default_rng(0)
    ids = get_raw_system("semantickitti").ids
    for i in range(scans):
        frame = f"{i:06d}"
        sk.write_points(root / f"sequences/08/velodyne/{frame}.bin", rng.normal(size=(points, 4)).astype(np.float32))
        gt = rng.choice(ids, points)
        sk.write_labels(root / f"sequences/08/labels/{frame}.label", gt)
        noisy = np.where(rng.random(points) < 0.2, rng.choice(ids, points), gt)
        sk.write_prediction(pred, "08", frame, noisy)


def main() -> None:
    args = common.parser(__doc__.splitlines()[0]).parse_args()
    from pc2d.datasets import semantickitti as sk
    from pc2d.datasets.evaluate import evaluate
    from pc2d.metrics import ConfusionMatrix
    from pc2d.taxonomy import get_mapping

    scans, points = (5, 30_000) if args.quick else (50, 120_000)
    repeat = args.repeat or (3 if args.quick else 5)
    tmp = Path(tempfile.mkdtemp(prefix="pc2d-bench-eval-"))
    try:
        root, pred = tmp / "data", tmp / "pred"
        write_sequence(root, pred, scans, points)
        seq = sk.Sequence(root, "08")
        mapping = get_mapping("semantickitti", "common10")
        gt_raw = seq.labels(0)
        gt = mapping(gt_raw)
        pr = mapping(sk.read_labels(seq.prediction_path(0, pred)) & 0xFFFF)
        cm = ConfusionMatrix(11)
        cases = [
            {"case": f"read scan+labels {points // 1000}k", **common.time_case(lambda: (seq.points(0), seq.labels(0)),
                                                                                repeat)},
            {"case": f"map labels {points // 1000}k", **common.time_case(lambda: mapping(gt_raw), repeat)},
            {"case": f"confusion update {points // 1000}k", **common.time_case(lambda: cm.update(gt, pr), repeat)},
        ]
        timing = common.time_case(lambda: evaluate("semantickitti", root, pred, "common10", progress=False),
                                  repeat=max(1, repeat // 2))
        cases.append({"case": f"evaluate {scans}x{points // 1000}k", **timing,
                      "scans_per_s": scans / timing["median_s"]})
        common.report("evaluate", {"scans": scans, "points": points, "quick": args.quick}, cases, args.out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
