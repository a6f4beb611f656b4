"""Fine-tuning with the first backbone stage frozen: those weights stay, the rest moves; new head when needed."""

import pytest
import torch
from torch.utils.data import Dataset

from pc2d.models2d.checkpoint import load_segmenter, save_checkpoint
from pc2d.models2d.config import Model2DConfig
from pc2d.models2d.zoo import build_segmenter
from pc2d.rare.config import FinetuneConfig
from pc2d.rare.finetune import finetune, first_stage, fit, freeze_first_stage, with_num_classes

TINY_SEGFORMER = {"name": "segformer-b0", "arch": {"hidden_sizes": [8, 16, 16, 16], "decoder_hidden_size": 16,
                                                   "num_attention_heads": [1, 1, 1, 1], "depths": [1, 1, 1, 1]}}
TINY_M2F = {"name": "mask2former-swin-tiny",
            "arch": {"num_queries": 4, "decoder_layers": 2, "encoder_layers": 1, "hidden_dim": 16,
                     "mask_feature_size": 16, "dim_feedforward": 16, "num_attention_heads": 2,
                     "train_num_points": 64},
            "backbone_arch": {"embed_dim": 8, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 1, 1], "window_size": 2,
                              "drop_path_rate": 0.0}}


class Stripes(Dataset):
    """Images whose left half is bright (class 1) and right half dark (class 2)."""

    def __len__(self) -> int:
        return 8

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        g = torch.Generator().manual_seed(i)
        image = torch.rand(3, 32, 32, generator=g) * 0.2
        image[:, :, :16] += 0.7
        label = torch.full((32, 32), 2, dtype=torch.int64)
        label[:, :16] = 1
        return {"image": image, "label": label}


def _model(spec: dict, num_classes: int):
    return build_segmenter(Model2DConfig(**spec), num_classes)


@pytest.mark.parametrize("spec", [TINY_SEGFORMER, TINY_M2F], ids=["segformer", "mask2former-swin"])
def test_frozen_first_stage_unchanged_rest_moved(spec: dict) -> None:
    torch.manual_seed(0)
    model = _model(spec, 3)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    frozen = {n for m in first_stage(model) for n, _ in m.named_parameters()}
    assert frozen
    cfg = FinetuneConfig(iterations=3, batch_size=2, lr=1e-3, backbone_lr_mult=1.0, freeze_first_stage=True)
    fit(model, Stripes(), cfg)
    names = set(freeze_first_stage(model))
    assert len(names) == len(frozen)
    params = dict(model.named_parameters())
    assert all(torch.equal(params[n].detach(), before[n]) for n in names)
    rest = [n for n in params if n not in names]
    assert sum(not torch.equal(params[n].detach(), before[n]) for n in rest) > 0.8 * len(rest)


def test_segformer_first_stage_is_stage0() -> None:
    model = _model(TINY_SEGFORMER, 3)
    names = freeze_first_stage(model)
    assert names and all(n.startswith("net.segformer.stages.0.") for n in names)
    assert any(".patch_embeddings." in n for n in names) and any(".blocks.0." in n for n in names)
    assert any(n.startswith("net.segformer.stages.0.layer_norm") for n in names)


def test_new_head_keeps_backbone(tmp_path) -> None:
    torch.manual_seed(0)
    pre = _model(TINY_SEGFORMER, 11)
    save_checkpoint(tmp_path / "pre.pt", pre, {"taxonomy": "common10", "modality": "rgb", "model": "segformer-b0"})
    model = with_num_classes(load_segmenter(tmp_path / "pre.pt")[0], 3)
    assert model.num_classes == 3 and model.net.decode_head.classifier.out_channels == 3
    old, new = pre.state_dict(), model.state_dict()
    assert all(torch.equal(old[k], new[k]) for k in new if not k.startswith("net.decode_head.classifier"))

    cfg = FinetuneConfig(iterations=20, batch_size=4, lr=3e-3, backbone_lr_mult=1.0)
    out = finetune(Stripes(), cfg, 3, tmp_path / "ft" / "checkpoint.pt", checkpoint=tmp_path / "pre.pt",
                   meta={"taxonomy": "rare"})
    tuned, meta = load_segmenter(out)
    assert meta["taxonomy"] == "rare" and meta["modality"] == "rgb" and meta["iteration"] == 20
    assert meta["init"] == str(tmp_path / "pre.pt")
    batch = torch.stack([Stripes()[i]["image"] for i in range(4)])
    pred = tuned(batch).argmax(1)
    assert (pred[:, :, :16] == 1).float().mean() > 0.9 and (pred[:, :, 16:] == 2).float().mean() > 0.9
    mtime = out.stat().st_mtime_ns
    finetune(Stripes(), cfg, 3, out, checkpoint=tmp_path / "pre.pt")  # finished: skipped
    assert out.stat().st_mtime_ns == mtime


@pytest.mark.parametrize("balance", [True, False])
def test_class_balance_reaches_the_loss(balance: bool) -> None:
    model = _model(TINY_SEGFORMER, 3)
    model.class_balance = not balance
    fit(model, Stripes(), FinetuneConfig(iterations=1, batch_size=2, class_balance=balance))
    assert model.class_balance is balance
