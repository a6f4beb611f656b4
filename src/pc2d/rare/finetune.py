"""Training a 2D model for N iterations on any dataset of ``{"image", "label"}`` items, optionally with the first
backbone stage frozen (paper §4.6: the PC2D-pretrained model is fine-tuned on 2D-labelled camera images for
10,000 iterations with the first Swin block frozen, so that the low-level filters learnt on point-cloud views
stay as they are while the rest adapts to the new classes).

The loop is this package's own small one (AdamW, poly decay, gradient clipping, backbone lr multiplier) because
it takes any dataset and a frozen parameter set; the models are ``pc2d.models2d`` ``Segmenter2D``s, so the
checkpoints it writes are ordinary 2D checkpoints that ensembles and ``pc2d pseudo-label`` load.
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset, RandomSampler

from pc2d.errors import ConfigError
from pc2d.models2d.train import optimizer_groups
from pc2d.models2d.zoo import Segmenter2D, network_class
from pc2d.rare.config import FinetuneConfig

log = logging.getLogger(__name__)


def first_stage(model: Segmenter2D) -> list[nn.Module]:
    """The modules of the first backbone stage: SegFormer ``stages[0]`` (patch embedding, blocks, norm);
    EfficientNet-Lite0: stem and stride-4 blocks;
    Swin: the patch embedding, ``layers[0]`` and the norm of stage 1's output (mmseg ``frozen_stages=1``)."""
    if model.kind == "segformer":
        return [model.net.segformer.stages[0]]
    if model.kind == "lite-seg":  # EfficientNet-Lite0: the stem and the blocks up to the stride-4 features
        enc = model.net.encoder
        return [enc._conv_stem, enc._bn0, *enc._blocks[:enc.taps[1] + 1]]
    backbone = model.backbone()
    swin = backbone.swin if hasattr(backbone, "swin") else backbone
    return [swin.embeddings, swin.encoder.layers[0], backbone.hidden_states_norms["stage1"]]


def freeze_first_stage(model: Segmenter2D) -> list[str]:
    """Switch off gradients of the first backbone stage; returns the frozen parameter names."""
    frozen = {id(p) for m in first_stage(model) for p in m.parameters()}
    names = []
    for name, p in model.named_parameters():
        if id(p) in frozen:
            p.requires_grad_(False)
            names.append(name)
    return names


def with_num_classes(model: Segmenter2D, num_classes: int) -> Segmenter2D:
    """The same network with a ``num_classes`` head: every tensor whose shape still fits is kept, the class
    head (and anything else sized by the class count) starts fresh."""
    if model.num_classes == num_classes:
        return model
    config = copy.deepcopy(model.net.config)
    config.num_labels = num_classes
    new = Segmenter2D(network_class(config.model_type)(config))
    old = model.state_dict()
    state = new.state_dict()
    kept = {k: v for k, v in old.items() if k in state and state[k].shape == v.shape}
    state.update(kept)
    new.load_state_dict(state)
    log.info("new %d-class head: %d of %d tensors kept", num_classes, len(kept), len(state))
    return new


def fit(model: Segmenter2D, dataset: Dataset, cfg: FinetuneConfig, device: str = "cpu",
        desc: str = "train 2D") -> list[float]:
    """Train ``model`` in place for ``cfg.iterations`` batches drawn with replacement; returns the loss per step.

    With ``cfg.freeze_first_stage`` the first backbone stage gets no gradient and stays in eval mode (no
    dropout / drop-path), so its weights end exactly as they started.
    """
    from tqdm import tqdm

    from pc2d.runtime import resolve_device

    if cfg.iterations <= 0 or cfg.batch_size <= 0:
        raise ConfigError(f"iterations and batch_size must be positive, got {cfg.iterations}, {cfg.batch_size}")
    device = resolve_device(device)  # the device rule of every stage (pc2d.runtime)
    torch.manual_seed(cfg.seed)
    frozen = freeze_first_stage(model) if cfg.freeze_first_stage else []
    model.class_balance = cfg.class_balance
    model.to(device).train()
    if frozen:
        for m in first_stage(model):
            m.eval()
    optimizer = torch.optim.AdamW(optimizer_groups(model, cfg.lr, cfg.backbone_lr_mult, cfg.weight_decay),
                                  lr=cfg.lr, weight_decay=cfg.weight_decay)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda t: max(0.0, 1.0 - t / cfg.iterations) ** cfg.poly_power)
    sampler = RandomSampler(dataset, replacement=True, num_samples=cfg.iterations * cfg.batch_size,
                            generator=torch.Generator().manual_seed(cfg.seed))
    loader = DataLoader(dataset, batch_size=cfg.batch_size, sampler=sampler, num_workers=cfg.num_workers,
                        drop_last=True)
    trainable = [p for p in model.parameters() if p.requires_grad]
    losses: list[float] = []
    bar = tqdm(loader, total=cfg.iterations, desc=desc, leave=False)
    for batch in bar:
        loss = model(batch["image"].to(device), batch["label"].to(device))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(trainable, cfg.grad_clip)
        optimizer.step()
        schedule.step()
        losses.append(float(loss.detach()))
        if len(losses) % max(1, cfg.log_every) == 0:
            bar.set_postfix(loss=f"{sum(losses[-cfg.log_every:]) / cfg.log_every:.3f}")
    model.eval()
    return losses


def start_model(num_classes: int, checkpoint: str | Path | None = None,
                model_cfg: dict[str, Any] | None = None) -> tuple[Segmenter2D, dict[str, Any]]:
    """The model a run starts from: a 2D checkpoint (head resized to ``num_classes``) or a fresh zoo model."""
    from pc2d.config import load_config
    from pc2d.models2d.checkpoint import load_segmenter
    from pc2d.models2d.config import Model2DConfig
    from pc2d.models2d.zoo import build_segmenter

    if checkpoint is not None:
        model, meta = load_segmenter(checkpoint)
        return with_num_classes(model, num_classes), {**meta, "init": str(checkpoint)}
    mcfg = load_config(Model2DConfig, [model_cfg or {}])
    return build_segmenter(mcfg, num_classes), {"model": mcfg.name, "init": "scratch"}


def finetune(dataset: Dataset, cfg: FinetuneConfig, num_classes: int, out: str | Path,
             checkpoint: str | Path | None = None, model_cfg: dict[str, Any] | None = None,
             meta: dict[str, Any] | None = None, device: str = "cpu") -> Path:
    """Train from ``checkpoint`` (or from scratch with ``model_cfg``) and save a 2D checkpoint at ``out``.

    A finished checkpoint at ``out`` is kept and the run skipped (re-runs resume at run granularity).
    """
    from pc2d.config import to_dict
    from pc2d.models2d.checkpoint import save_checkpoint

    out = Path(out)
    if out.exists():
        return out
    model, start_meta = start_model(num_classes, checkpoint, model_cfg)
    losses = fit(model, dataset, cfg, device, desc=f"train {out.parent.name}")
    record = {**start_meta, **(meta or {}), "iteration": cfg.iterations, "finetune": to_dict(cfg),
              "final_loss": sum(losses[-10:]) / len(losses[-10:])}
    save_checkpoint(out, model.cpu(), record)
    return out
