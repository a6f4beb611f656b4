"""Pseudo-labelling settings of the demo: which 2D members vote, how many views of which families, at which
inference scale, which occlusion test and margin, smoothing, which 3D model is the prior, how long the scenes are.
Pseudo-labels of the demo target's validation sequence 10 (the only target labels that may choose a setting),
scored against its labels, world seeds 0-2.

    python benchmarks/fusion_settings.py [--quick] [--seeds 0,1,2] [--demo DIR] [--work DIR] [--variants A,B]

Reads the 2D ensembles of a finished ``python benchmarks/demo.py`` run (``--demo``, default ``demo_seeds/``),
prepares sequence 10 of each seed's target world into ``--work`` and pseudo-labels it with the demo fusion preset
plus each variant's overrides (a variant that names a member the run did not train is skipped: the demo trains
only the members that vote, so a demo run has no depth member). Writes ``benchmarks/results/fusion_settings.json``:
per seed and variant the pseudo-label mIoU, IoU per class and time, and per variant the mean ± std over the seeds
and its difference from the reference, the demo's 60 views at 1x before they became 240 views at 2x.
``--quick``: seed 0, the reference and one member.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

from common import parser, report_variants, slug

VIEWS = {"car": 24, "conic": 24, "top": 6, "bottom": 6}  # 60 views per scene: the demo's before 240 at 2x


def views(factor: int, scale: float = 1.0, **more: Any) -> dict[str, Any]:
    """Fusion overrides: the 60 views' counts times ``factor`` (the same family proportions), inference at
    ``scale``, and ``more``."""
    return {"counts": {family: n * factor for family, n in VIEWS.items()}, "infer_scale": scale, **more}


def families(**counts: int) -> dict[str, Any]:
    """Fusion overrides: 240 views at 2x (the demo's) split over the families as ``counts`` says (0 for the rest)."""
    assert sum(counts.values()) == 240, counts
    return views(4, 2.0, counts={family: counts.get(family, 0) for family in VIEWS})


REFERENCE = "60 views at 1x"
# name -> fusion overrides on top of the demo preset; each names its views and inference scale, so that the
# variants stay what they say whatever the preset ships
VARIANTS: dict[str, dict[str, Any]] = {
    REFERENCE: views(1),
    "60 views at 1x, depth only": views(1, modalities=["depth"]),
    "60 views at 1x, intensity only": views(1, modalities=["intensity"]),
    "60 views at 1x, normals only": views(1, modalities=["normals"]),
    "60 views at 1x, intensity+depth+normals": views(1, modalities=["intensity", "depth", "normals"]),
    "60 views at 1x, z-buffer occlusion": views(1, occlusion="zbuffer"),
    "60 views at 1x, kNN smoothing 16": views(1, smooth_k=16),
    "60 views at 1x, hard votes": views(1, label_from="votes"),
    "60 views at 1.5x": views(1, 1.5),
    "60 views at 2x": views(1, 2.0),
    "120 views at 1x": views(2),
    "240 views at 1x": views(4),
    "120 views at 2x": views(2, 2.0),
    "240 views at 2x": views(4, 2.0),
    "240 views at 1.5x": views(4, 1.5),
    # the demo's views with another occlusion margin (the paper's delta: 0.5 m), another test, or kNN smoothing
    "240 views at 2x, occlusion margin 0.25 m": views(4, 2.0, delta=0.25),
    "240 views at 2x, occlusion margin 1 m": views(4, 2.0, delta=1.0),
    "240 views at 2x, z-buffer occlusion": views(4, 2.0, occlusion="zbuffer"),
    "240 views at 2x, kNN smoothing 16": views(4, 2.0, smooth_k=16),
    # the demo's views, one thing class per object: connected cells of 0.25 m or 0.5 m (fusion.object_voxel,
    # pc2d.fusion.objects); the preset's precision (bf16 where the CPU computes it natively)
    "240 views at 2x, objects of 0.25 m cells": views(4, 2.0, object_voxel=0.25),
    "240 views at 2x, objects of 0.5 m cells": views(4, 2.0, object_voxel=0.5),
    # the demo's views through the 2D members in bf16 autocast (fusion.amp; fp32 on a CPU unless asked for)
    "240 views at 2x, bf16 inference": views(4, 2.0, amp="bf16"),
    # and each view's scores averaged with its mirror image's (fusion.infer_flip, mmseg's flip test-time augmentation)
    "240 views at 2x, bf16 inference, flip": views(4, 2.0, amp="bf16", infer_flip=True),
    # the demo's views from fewer families: does one family mislead the vote?
    "240 views at 2x, no top views": families(car=108, conic=108, bottom=24),
    "240 views at 2x, no bottom views": families(car=108, conic=108, top=24),
    "240 views at 2x, car and conic views only": families(car=120, conic=120),
    "240 views at 2x, car views only": families(car=240),
    # shorter target scenes (the demo's 80-scan sequences make one 80-scan scene, 8 s; the demo source's nuScenes
    # scenes are 4 s): a moving vehicle's trail in the registered scene is shorter
    "240 views at 2x, 40-scan scenes": views(4, 2.0, scans_per_scene=40),
    # a second round: the run's fine-tuned model as the vote's 3D prior instead of its source-only model
    # (PRIOR_FROM: the stage whose model.pt is the prior), at the demo's weight and at 0.5
    "240 views at 2x, the fine-tuned model as the prior": views(4, 2.0, prior_from="finetuned"),
    "240 views at 2x, the fine-tuned model as the prior at 0.5": views(4, 2.0, prior_from="finetuned",
                                                                     prior_weight=0.5),
}
PRIOR_FROM = "prior_from"  # a variant key, not a fusion setting: the run's stage that gives the prior
SCENE_SCANS = "scans_per_scene"  # a variant key, not a fusion setting: the scenes' length (the demo's: its preset)


def prepare_sequence_10(root: Path, work: Path, per_scene: int | None) -> Path:
    """Sequence 10 of the target ``root`` prepared with the demo's scenes preset, or with ``per_scene`` scans per
    scene, into ``work`` (a re-run reuses it)."""
    from pc2d.config import load_config
    from pc2d.scenes.config import PrepareConfig
    from pc2d.scenes.prepare import prepare_dataset

    out = work / ("scenes10" if per_scene is None else f"scenes10_{per_scene}_scans")
    more = {} if per_scene is None else {"scans_per_scene": per_scene}
    prepare_dataset(load_config(PrepareConfig, ["demo", {"dataset": "semantickitti", "root": str(root),
                                                         "out": str(out), "split": "val", "sequences": ["10"],
                                                         **more}], group="scenes"))
    return out


def score_variant(out: Path, cfg: Any, scenes: Path, ensemble: Any, root: Path, device: str) -> dict[str, Any]:
    """Pseudo-label the prepared ``scenes`` of sequence 10 into ``out`` and score them against ``root``'s labels.
    Only the score stays on disk (``out/score.json``: one variant's votes take half a gigabyte per seed), and a
    re-run skips the scored variants."""
    from pc2d.datasets.evaluate import evaluate
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.io import write_json

    done = out / "score.json"
    if done.exists():
        return json.loads(done.read_text())
    t0 = time.perf_counter()
    pseudo_label_scenes(find_scenes(scenes), ensemble, cfg, out, device=device, progress=False)
    rep = evaluate("semantickitti", root, out, "common10", ["10"], progress=False).report("semantickitti")
    rec = {"miou": rep["miou"], "seconds": time.perf_counter() - t0, "iou": rep["iou"]}
    shutil.rmtree(out)
    out.mkdir(parents=True)
    write_json(done, rec)
    return rec


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds of the demo run")
    p.add_argument("--demo", type=Path, default=Path("demo_seeds"), help="the finished demo run")
    p.add_argument("--work", type=Path, default=Path("fusion_settings"), help="scenes and pseudo-labels (resumed)")
    p.add_argument("--variants", default="", help="comma-separated folder names of the variants to run (default: all)")
    args = p.parse_args()
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from pc2d.config import load_config
    from pc2d.fusion.config import FusionConfig
    from pc2d.models2d.ensemble import load_ensemble

    seeds = [0] if args.quick else [int(k) for k in args.seeds.split(",")]
    names = [REFERENCE, "60 views at 1x, intensity only"] if args.quick else [
        n for n in VARIANTS if n == REFERENCE or not args.variants or slug(n) in args.variants.split(",")]
    cases, per_variant = [], {}
    for seed in seeds:
        run, work = args.demo / f"seed-{seed}", args.work / f"seed-{seed}"
        root = run / "simulate" / "target"
        ensemble = load_ensemble(run / "train_2d" / "ensemble.yaml", args.device)
        trained = {m.modality for m in ensemble.members}

        for name in names:
            missing = sorted(set(VARIANTS[name].get("modalities", ())) - trained)
            if missing:  # the demo trains only the members that vote
                print(f"seed {seed}: {name}: skipped, the run's ensemble has no {', '.join(missing)} member")
                continue
            # the demo's 3D prior (fusion.prior_weight) is the run's source-only model, as `pc2d demo` gives it
            overrides = dict(VARIANTS[name])
            prior = run / overrides.pop(PRIOR_FROM, "source_only") / "model.pt"
            scenes = prepare_sequence_10(root, work, overrides.pop(SCENE_SCANS, None))
            own = {"seed": seed, "prior_checkpoint": str(prior)}
            cfg = load_config(FusionConfig, ["demo", {**own, **overrides}], group="fusion")
            rec = score_variant(work / slug(name), cfg, scenes, ensemble, root, args.device)
            cases.append({"case": f"seed {seed}: {name}", "seed": seed, "variant": name, **rec})
            per_variant.setdefault(name, []).append(rec["miou"])
    report_variants("fusion_settings" if not args.quick else "fusion_settings_quick",
                    {"seeds": seeds, "demo": str(args.demo), "work": str(args.work), "device": args.device,
                     "metric": "pseudo-label mIoU (common10) of validation sequence 10",
                     "note": "time: pseudo-labelling of sequence 10 (0 when resumed) and its scoring"},
                    cases, per_variant, REFERENCE, "minus_reference", args.out)


if __name__ == "__main__":
    main()
