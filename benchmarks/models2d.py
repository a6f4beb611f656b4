"""2D zoo throughput: training iterations/s and inference images/s per model at 512x256 and 1024x512.

A training iteration is the loss (SegFormer cross-entropy; Mask2Former Hungarian-matched mask/dice/class
losses), backward and an AdamW step on a batch of random images and labels of the taxonomy's 11 classes;
inference is ``predict_probs`` (probabilities at input resolution). ``--quick``: segformer-b0,
efficientnet-lite0 (the demo's model) and mask2former-swin-tiny at 512x256, batch 2, few repeats. Run: ``python benchmarks/models2d.py [--quick]
[--device cuda]``.

Besides wall-clock seconds at the harness's thread count, CPU cases record ``cpu_s_1thread``: the process CPU
time of one call with a single torch thread (best of the repeats); on a shared machine it measures the model's
own work while the 2-thread wall time also measures the other processes. The 1-minute load average is recorded.
"""

from __future__ import annotations

import os

from common import cpu_seconds_one_thread, parser, report, time_case

NUM_CLASSES = 11


def cases_for(name: str, width: int, height: int, batch: int, repeat: int, device: str) -> list[dict]:
    """The training and the inference case of one model at one resolution."""
    import torch

    from pc2d.models2d.config import Model2DConfig
    from pc2d.models2d.zoo import build_segmenter, predict_probs

    torch.manual_seed(0)
    model = build_segmenter(Model2DConfig(name), NUM_CLASSES).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    images = torch.rand(batch, 3, height, width, device=device)
    labels = torch.randint(0, NUM_CLASSES, (batch, height, width), device=device)

    def train_step() -> None:
        model.train()
        loss = model(images, labels)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    def infer() -> None:
        predict_probs(model, images)

    base = {"model": name, "resolution": f"{width}x{height}", "batch": batch,
            "params_m": round(sum(p.numel() for p in model.parameters()) / 1e6, 2)}
    out = []
    for kind, fn in (("train", train_step), ("inference", infer)):
        t = time_case(fn, repeat=repeat, warmup=1, device=device)
        case = {**base, "case": kind, **t}
        if kind == "train":
            case["iter_per_s"] = 1.0 / t["median_s"]
        else:
            case["images_per_s"] = batch / t["median_s"]
        if device == "cpu":
            case["cpu_s_1thread"] = cpu_seconds_one_thread(fn, max(1, repeat // 2))
        out.append(case)
    return out


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    from pc2d.models2d.zoo import ZOO

    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    models = ["segformer-b0", "efficientnet-lite0", "mask2former-swin-tiny"] if args.quick else list(ZOO)
    resolutions = [(512, 256)] if args.quick else [(512, 256), (1024, 512)]
    batch = 2
    repeat = args.repeat or (3 if args.quick else 2)
    load = os.getloadavg()[0]
    cases = [c for name in models for (w, h) in resolutions
             for c in cases_for(name, w, h, batch, repeat, args.device)]
    report("models2d", {"quick": args.quick, "device": args.device, "batch": batch, "repeat": repeat,
                        "num_classes": NUM_CLASSES, "load_avg_1min": load}, cases, args.out)


if __name__ == "__main__":
    main()
