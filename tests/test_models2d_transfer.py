"""The models2d trainer from another checkpoint (``init``) with the first backbone stage frozen: those weights
stay bit-identical, the rest moves; a new head when the class count differs (models2d.transfer)."""

from pathlib import Path

import pytest
import torch
from torch.utils.data import Dataset

from pc2d.config import load_config, to_dict
from pc2d.models2d.checkpoint import load_segmenter, save_checkpoint
from pc2d.models2d.config import Model2DConfig, Train2DConfig
from pc2d.models2d.train import same_run_or_refuse, train_model
from pc2d.models2d.transfer import first_stage, freeze_first_stage, train_mode, with_num_classes
from pc2d.models2d.zoo import build_segmenter

TINY_SEGFORMER = {"name": "segformer-b0", "arch": {"hidden_sizes": [8, 16, 16, 16], "decoder_hidden_size": 16,
                                                   "num_attention_heads": [1, 1, 1, 1], "depths": [1, 1, 1, 1]}}
TINY_M2F = {"name": "mask2former-swin-tiny",
            "arch": {"num_queries": 4, "decoder_layers": 2, "encoder_layers": 1, "hidden_dim": 16,
                     "mask_feature_size": 16, "dim_feedforward": 16, "num_attention_heads": 2,
                     "train_num_points": 64},
            "backbone_arch": {"embed_dim": 8, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 1, 1], "window_size": 2,
                              "drop_path_rate": 0.0}}
# the trainer's augmentation off: the stripes stay where the labels say
NO_AUGMENT = {"crop_height": 32, "crop_width": 32, "scale_min": 1.0, "scale_max": 1.0, "flip": 0.0,
              "photometric_modalities": []}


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


def _config(spec: dict, **keys) -> Train2DConfig:
    base = {"model": spec, "taxonomy": "rare", "device": "cpu", "batch_size": 2, "augment": NO_AUGMENT,
            "optim": {"lr": 1e-3, "backbone_lr_mult": 1.0, "grad_clip": 1.0}}
    return load_config(Train2DConfig, [base, keys])


def _checkpoint(path: Path, spec: dict, num_classes: int) -> dict[str, torch.Tensor]:
    torch.manual_seed(0)
    model = _model(spec, num_classes)
    save_checkpoint(path, model, {"taxonomy": "rare", "modality": "rgb", "model": spec["name"]})
    return {k: v.clone() for k, v in model.state_dict().items()}


@pytest.mark.parametrize("spec", [TINY_SEGFORMER, TINY_M2F], ids=["segformer", "mask2former-swin"])
def test_trainer_keeps_frozen_first_stage_bit_identical(tmp_path, spec: dict) -> None:
    before = _checkpoint(tmp_path / "init.pt", spec, 3)
    cfg = _config(spec, iterations=3, init=str(tmp_path / "init.pt"), freeze_first_stage=True)
    result = train_model(cfg, "rgb", Stripes(), None, tmp_path / "run", 3)
    trained = load_segmenter(result.checkpoint)[0]
    names = set(freeze_first_stage(trained))
    assert names == {n for n, p in result.model.named_parameters() if not p.requires_grad}
    after = trained.state_dict()
    assert all(torch.equal(after[n], before[n]) for n in names)
    rest = [n for n, _ in trained.named_parameters() if n not in names]
    assert sum(not torch.equal(after[n], before[n]) for n in rest) > 0.8 * len(rest)


def test_frozen_first_stage_stays_in_eval_mode() -> None:
    model = _model(TINY_M2F, 3)
    train_mode(model, frozen=True)
    stage = {id(m) for s in first_stage(model) for m in s.modules()}
    assert stage and all(not m.training for m in model.modules() if id(m) in stage)
    assert all(m.training for m in model.modules() if id(m) not in stage and not any(
        id(c) in stage for c in m.modules()))
    train_mode(model, frozen=False)
    assert all(m.training for m in model.modules())


def test_segformer_first_stage_is_stage0() -> None:
    model = _model(TINY_SEGFORMER, 3)
    names = freeze_first_stage(model)
    assert names and all(n.startswith("net.segformer.stages.0.") for n in names)
    assert any(".patch_embeddings." in n for n in names) and any(".blocks.0." in n for n in names)
    assert any(n.startswith("net.segformer.stages.0.layer_norm") for n in names)


def test_new_head_keeps_backbone(tmp_path) -> None:
    old = _checkpoint(tmp_path / "pre.pt", TINY_SEGFORMER, 11)
    model = with_num_classes(load_segmenter(tmp_path / "pre.pt")[0], 3)
    assert model.num_classes == 3 and model.net.decode_head.classifier.out_channels == 3
    new = model.state_dict()
    assert all(torch.equal(old[k], new[k]) for k in new if not k.startswith("net.decode_head.classifier"))

    cfg = _config(TINY_SEGFORMER, iterations=20, batch_size=4, optim={"lr": 3e-3}, init=str(tmp_path / "pre.pt"))
    out = train_model(cfg, "rgb", Stripes(), None, tmp_path / "ft", 3).checkpoint
    tuned, meta = load_segmenter(out)
    assert meta["taxonomy"] == "rare" and meta["modality"] == "rgb" and meta["iteration"] == 20
    assert meta["train_config"]["init"] == str(tmp_path / "pre.pt") and meta["model"] == "segformer-b0"
    batch = torch.stack([Stripes()[i]["image"] for i in range(4)])
    pred = tuned(batch).argmax(1)
    assert (pred[:, :, :16] == 1).float().mean() > 0.9 and (pred[:, :, 16:] == 2).float().mean() > 0.9
    mtime = out.stat().st_mtime_ns
    assert train_model(cfg, "rgb", Stripes(), None, tmp_path / "ft", 3).skipped  # finished: skipped
    assert out.stat().st_mtime_ns == mtime


def test_records_without_the_new_keys_are_the_same_run(tmp_path) -> None:
    cfg = _config(TINY_SEGFORMER, iterations=1)
    old = {k: v for k, v in to_dict(cfg).items() if k not in ("init", "freeze_first_stage")}
    record = {"meta": {"train_config": old, "modality": "rgb"}}
    assert same_run_or_refuse(record, cfg, "rgb", tmp_path / "checkpoint.pt", force=False) is record


@pytest.mark.parametrize("balance", [True, False])
def test_class_balance_reaches_the_loss(tmp_path, balance: bool) -> None:
    result = train_model(_config(TINY_SEGFORMER, iterations=1, class_balance=balance), "rgb", Stripes(), None,
                         tmp_path, 3)
    assert result.model.class_balance is balance
