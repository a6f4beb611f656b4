"""2D precision: SegFormer-b0 training step and inference in fp32 and with ``amp=bf16`` autocast, as ratios.

The demo trains SegFormer-b0 on the CPU on 128x256 crops, batch 4; inference runs on whole 512x256 views. Each
case times the same model and batch under both precisions in one run (``pc2d.runtime``, as the
2D trainer and the pseudo-labelling use it), and the bf16 case records ``speedup`` = fp32 median / bf16 median. ``--quick``: the demo crop only, few repeats.
Run: ``python benchmarks/amp2d.py [--quick] [--device cuda]``. bf16 pays only on a CPU with native bf16 (AVX512-BF16
or AMX, ``cpu_native_bf16`` in the parameters): elsewhere torch emulates it (``results/amp2d_avx2.json``: an
AVX2-only CPU, ``--quick --out benchmarks/results/amp2d_avx2.json``).
"""

from __future__ import annotations

import os

from common import parser, report, time_case

NUM_CLASSES = 11


def cases_for(width: int, height: int, batch: int, repeat: int, device: str) -> list[dict]:
    """Train and inference cases of SegFormer-b0 at one size, fp32 then bf16."""
    import torch

    from pc2d.models2d.config import Model2DConfig
    from pc2d.runtime import autocast, autocast_dtype
    from pc2d.models2d.zoo import build_segmenter, predict_probs

    torch.manual_seed(0)
    dev = torch.device(device)
    model = build_segmenter(Model2DConfig("segformer-b0"), NUM_CLASSES).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    images = torch.rand(batch, 3, height, width, device=device)
    labels = torch.randint(0, NUM_CLASSES, (batch, height, width), device=device)
    out, fp32 = [], {}
    for amp in ("none", "bf16"):
        dtype = autocast_dtype(amp, dev)

        def train_step() -> None:
            model.train()
            with autocast(dtype, dev):
                loss = model(images, labels)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()

        def infer() -> None:
            with autocast(dtype, dev):
                predict_probs(model, images)

        for kind, fn in (("train", train_step), ("inference", infer)):
            t = time_case(fn, repeat=repeat, warmup=2, device=device)
            case = {"model": "segformer-b0", "resolution": f"{width}x{height}", "batch": batch, "case": kind,
                    "precision": "fp32" if amp == "none" else "bf16", **t}
            if amp == "none":
                fp32[kind] = t["median_s"]
            else:
                case["speedup"] = fp32[kind] / t["median_s"]
            out.append(case)
    return out


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    sizes = [(256, 128, 4)] if args.quick else [(256, 128, 4), (512, 256, 2), (1024, 512, 2)]
    repeat = args.repeat or (5 if args.quick else 8)
    load = os.getloadavg()[0]
    cases = [c for (w, h, b) in sizes for c in cases_for(w, h, b, repeat, args.device)]
    import torch

    from pc2d.runtime import cpu_has_bf16

    report("amp2d", {"quick": args.quick, "device": args.device, "repeat": repeat, "num_classes": NUM_CLASSES,
                     "load_avg_1min": load, "cpu": torch.cpu.get_capabilities().get("cpu_name"),
                     "cpu_native_bf16": cpu_has_bf16()}, cases, args.out)


if __name__ == "__main__":
    main()
