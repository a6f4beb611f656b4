"""2D training: augmentations, data order, learning on a tiny PC2D problem, exact resume, DDP, the CLI."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import socket
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp
import yaml
from torch.utils.data import Dataset
from typer.testing import CliRunner

from pc2d.config import load_config
from pc2d.errors import ConfigError
from pc2d.metrics import ConfusionMatrix
from pc2d.models2d.augment import augment_batch
from pc2d.models2d.checkpoint import read_checkpoint
from pc2d.models2d.config import AugmentConfig, Train2DConfig
from pc2d.models2d.data import build_datasets
from pc2d.models2d.ensemble import class_weights_from_val, load_ensemble
from pc2d.runtime import autocast_dtype
from pc2d.models2d.train import batch_indices, param_groups, train_model
from pc2d.models2d.zoo import build_segmenter, predict_probs


class Boxes(Dataset):
    """Views with learnable structure: boxes of classes 1..4 on background, class c at grey level 0.1 + 0.2c."""

    def __init__(self, n: int, seed: int, fail_at: int | None = None):
        self.n, self.seed, self.fail_at, self.calls = n, seed, fail_at, 0

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        self.calls += 1
        if self.fail_at is not None and self.calls > self.fail_at:
            raise RuntimeError("simulated crash")
        g = torch.Generator().manual_seed(self.seed * 100003 + i)
        lab = torch.zeros(32, 64, dtype=torch.long)
        for c in range(1, 5):
            y, x = int(torch.randint(0, 24, (), generator=g)), int(torch.randint(0, 52, (), generator=g))
            lab[y:y + 10, x:x + 16] = c
        grey = (0.1 + 0.2 * lab.float()) * (lab > 0) + 0.03 * torch.randn(32, 64, generator=g)
        return {"image": grey.clamp(0, 1).expand(3, -1, -1).clone(), "label": lab}


def tiny_cfg(*overrides: str) -> Train2DConfig:
    return load_config(Train2DConfig, ["tiny"], list(overrides), group="models2d")


@pytest.fixture(scope="module")
def toy_scenes(tmp_path_factory) -> Path:
    """Two prepared toy street scenes (road, sidewalk, terrain, a car) for the on-the-fly PC2D dataset."""
    from toy_scene import write_toy_scene

    root = tmp_path_factory.mktemp("scenes")
    for seed in range(2):
        write_toy_scene(root, name=f"toy{seed}", seed=seed)
    return root


def test_augment_resize_crop_flip_exact() -> None:
    images = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).view(2, 3, 4, 6) / 200
    labels = torch.arange(2 * 4 * 6).view(2, 4, 6)
    cfg = AugmentConfig(crop_height=4, crop_width=6, scale_min=1.0, scale_max=1.0, flip=1.0)
    out_i, out_l = augment_batch(images, labels, "depth", cfg, 255, torch.Generator().manual_seed(0))
    assert torch.equal(out_i, images.flip(-1)) and torch.equal(out_l, labels.flip(-1))
    cfg = AugmentConfig(crop_height=6, crop_width=8, scale_min=1.0, scale_max=1.0, flip=0.0)
    out_i, out_l = augment_batch(images, labels, "depth", cfg, 255, torch.Generator().manual_seed(0))
    assert out_l.shape == (2, 6, 8) and torch.equal(out_l[:, :4, :6], labels)
    assert (out_l[:, 4:] == 255).all() and (out_l[:, :, 6:] == 255).all() and (out_i[:, :, 4:] == 0).all()


def test_photometric_jitter_only_for_colour_like_modalities() -> None:
    images, labels = torch.full((8, 3, 4, 4), 0.5), torch.zeros(8, 4, 4, dtype=torch.long)
    cfg = AugmentConfig(crop_height=4, crop_width=4, scale_min=1.0, scale_max=1.0, flip=0.0)
    depth, _ = augment_batch(images, labels, "depth", cfg, 255, torch.Generator().manual_seed(0))
    grey, _ = augment_batch(images, labels, "intensity", cfg, 255, torch.Generator().manual_seed(0))
    assert torch.equal(depth, images)
    assert not torch.equal(grey, images) and grey.min() >= 0 and grey.max() <= 1
    assert torch.equal(grey[:, 0], grey[:, 2])  # a grey image stays grey


def test_batch_indices_are_epochs_of_permutations_split_over_ranks() -> None:
    one_epoch = [i for it in range(5) for i in batch_indices(20, it, 4, 0, 1, seed=3)]
    assert sorted(one_epoch) == list(range(20))
    ranks = [batch_indices(20, 0, 4, r, 2, seed=3) for r in range(2)]
    assert ranks[0] + ranks[1] == one_epoch[:8]
    assert batch_indices(20, 5, 4, 0, 1, seed=3) != one_epoch[:4]  # the next epoch is another permutation


def test_param_groups_backbone_lr_and_no_decay() -> None:
    cfg = tiny_cfg("optim.lr=1e-3", "optim.backbone_lr_mult=0.1")
    model = build_segmenter(cfg.model, 11)
    groups = param_groups(model, cfg)
    assert sorted((g["lr"], g["weight_decay"]) for g in groups) == [(1e-4, 0.0), (1e-4, 0.05), (1e-3, 0.0), (1e-3, 0.05)]
    backbone = {id(p) for p in model.backbone().parameters()}
    norm = model.net.segformer.stages[0].patch_embeddings.layer_norm.weight
    group_of = {id(p): g for g in groups for p in g["params"]}
    assert group_of[id(norm)]["weight_decay"] == 0.0 and id(norm) in backbone
    assert sum(len(g["params"]) for g in groups) == len(list(model.parameters()))


def _miou(model, dataset, num_classes: int) -> tuple[float, float]:
    """(mIoU of the model, mIoU of the best constant predictor) on every item of ``dataset``."""
    images = torch.stack([dataset[i]["image"] for i in range(len(dataset))])
    labels = torch.stack([dataset[i]["label"] for i in range(len(dataset))])
    model_cm, const_cm = ConfusionMatrix(num_classes), ConfusionMatrix(num_classes)
    pred = predict_probs(model, images).argmax(dim=1)
    model_cm.update(labels.flatten().numpy(), pred.flatten().numpy())
    counts = torch.bincount(labels.flatten(), minlength=num_classes)
    counts[0] = 0
    const_cm.update(labels.flatten().numpy(), torch.full_like(labels, int(counts.argmax())).flatten().numpy())
    return model_cm.scores()["miou"], const_cm.scores()["miou"]


def test_tiny_preset_learns_a_pc2d_problem(tmp_path, toy_scenes) -> None:
    cfg = tiny_cfg("data.pc2d_overrides=[length=2000,val_length=16]")
    train_set, val_set = build_datasets(cfg, "intensity", toy_scenes)
    result = train_model(cfg, "intensity", train_set, val_set, tmp_path, 11)
    losses = result.losses
    assert len(losses) == 300
    assert sum(losses[-50:]) / 50 < 0.6 * sum(losses[:20]) / 20
    miou, constant = _miou(result.model, val_set, 11)
    assert miou > constant + 0.15, (miou, constant)
    assert result.val["miou"] == pytest.approx(miou, abs=1e-6)  # the run's own validation agrees
    assert (tmp_path / "tb").is_dir() and read_checkpoint(tmp_path / "checkpoint.pt")["meta"]["iteration"] == 300


def test_resume_continues_exactly_after_a_crash(tmp_path) -> None:
    cfg = tiny_cfg("iterations=30", "checkpoint_every=10")
    straight = train_model(cfg, "intensity", Boxes(64, 0), None, tmp_path / "a", 5)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train_model(cfg, "intensity", Boxes(64, 0, fail_at=4 * 15), None, tmp_path / "b", 5)
    saved = read_checkpoint(tmp_path / "b" / "checkpoint.pt")
    assert saved["meta"]["iteration"] == 10
    assert all(s["step"] == 10 for s in saved["train_state"]["optimizer"]["state"].values())
    resumed = train_model(cfg, "intensity", Boxes(64, 0), None, tmp_path / "b", 5, resume=True)
    assert resumed.losses == straight.losses[10:]
    a, b = straight.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    final = read_checkpoint(tmp_path / "b" / "checkpoint.pt")["train_state"]["optimizer"]["state"]
    assert all(s["step"] == 30 for s in final.values())
    again = train_model(cfg, "intensity", Boxes(64, 0), None, tmp_path / "b", 5, resume=True)
    assert again.skipped and again.losses == []  # finished runs are skipped


def test_a_folder_trained_with_other_settings_is_refused_unless_forced(tmp_path) -> None:
    """Skipping or continuing a finished member is honest only with the same settings: another learning rate
    or modality is refused naming what changed; more iterations continue; --force starts afresh."""
    from pc2d.errors import DataError

    cfg = tiny_cfg("iterations=10")
    first = train_model(cfg, "intensity", Boxes(64, 0), None, tmp_path, 5)
    with pytest.raises(DataError, match=r"optim\.lr: 0\.005 -> 0\.002.*--force"):
        train_model(tiny_cfg("iterations=10", "optim.lr=0.002"), "intensity", Boxes(64, 0), None, tmp_path, 5)
    with pytest.raises(DataError, match="modality: intensity -> depth"):
        train_model(cfg, "depth", Boxes(64, 0), None, tmp_path, 5)
    assert train_model(cfg, "intensity", Boxes(64, 0), None, tmp_path, 5).skipped
    longer = train_model(tiny_cfg("iterations=12"), "intensity", Boxes(64, 0), None, tmp_path, 5, resume=True)
    assert len(longer.losses) == 2 and not longer.skipped
    forced = train_model(tiny_cfg("iterations=10", "optim.lr=0.002"), "intensity", Boxes(64, 0), None, tmp_path, 5,
                         force=True)
    assert len(forced.losses) == 10 and forced.losses[0] == first.losses[0]
    meta = read_checkpoint(tmp_path / "checkpoint.pt")["meta"]
    assert meta["train_config"]["optim"]["lr"] == 0.002


def test_bf16_native_autocasts_only_on_a_cpu_that_computes_bf16(monkeypatch: pytest.MonkeyPatch) -> None:
    import pc2d.runtime as runtime

    cpu = torch.device("cpu")
    for native, dtype in ((True, torch.bfloat16), (False, None)):
        monkeypatch.setattr(runtime, "cpu_has_bf16", lambda native=native: native)
        assert autocast_dtype("bf16-native", cpu) is dtype
        assert autocast_dtype("bf16-native", cpu, cpu=False) is None  # the 3D model stays fp32 on a CPU
        assert autocast_dtype("auto", cpu) is None


def test_bf16_on_cpu_learns_with_fp32_weights(tmp_path) -> None:
    assert autocast_dtype("bf16", torch.device("cpu")) is torch.bfloat16
    assert autocast_dtype("auto", torch.device("cpu")) is None  # CPU runs stay fp32 unless asked
    with pytest.raises(ConfigError, match="amp must be one of"):
        autocast_dtype("fp8", torch.device("cpu"))
    fp32 = train_model(tiny_cfg("iterations=60"), "intensity", Boxes(64, 0), None, tmp_path / "fp32", 5)
    bf16 = train_model(tiny_cfg("iterations=60", "amp=bf16"), "intensity", Boxes(64, 0), None, tmp_path / "bf16", 5)
    assert bf16.losses != fp32.losses  # autocast really ran
    assert sum(bf16.losses[-10:]) / 10 < 0.6 * sum(bf16.losses[:10]) / 10
    saved = read_checkpoint(tmp_path / "bf16" / "checkpoint.pt")["state_dict"]
    assert all(v.dtype == torch.float32 for v in saved.values() if v.is_floating_point())


def _ddp_worker(rank: int, port: int, out: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE="2", RANK=str(rank),
                      LOCAL_RANK=str(rank), HF_HUB_OFFLINE="1")
    torch.set_num_threads(1)
    result = train_model(tiny_cfg("iterations=12", "checkpoint_every=100"), "intensity", Boxes(64, 0), None,
                         Path(out) / "run", 5)
    torch.save(result.model.state_dict(), Path(out) / f"rank{rank}.pt")


def test_ddp_two_cpu_processes_end_with_identical_weights(tmp_path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mp.spawn(_ddp_worker, args=(port, str(tmp_path)), nprocs=2, join=True)
    w0, w1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(2))
    assert all(torch.equal(w0[k], w1[k]) for k in w0)
    meta = read_checkpoint(tmp_path / "run" / "checkpoint.pt")["meta"]
    assert (meta["iteration"], meta["world_size"]) == (12, 2)
    start = build_segmenter(tiny_cfg().model, 5).state_dict()  # and training moved them
    assert not all(torch.equal(start[k], w0[k]) for k in w0)


def test_cli_trains_an_ensemble_and_skips_finished_members(tmp_path, toy_scenes) -> None:
    from pc2d.cli import app

    args = ["train-2d", "--modality", "intensity,depth", "--scenes", str(toy_scenes), "--out", str(tmp_path),
            "--preset", "tiny", "iterations=6", "data.pc2d_overrides=[val_length=4]", "member_class_weights=val_iou"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ensemble = yaml.safe_load((tmp_path / "ensemble.yaml").read_text())
    assert [m["checkpoint"] for m in ensemble["members"]] == ["intensity/checkpoint.pt", "depth/checkpoint.pt"]
    vals = [read_checkpoint(tmp_path / m / "checkpoint.pt")["meta"]["val"]["iou"] for m in ("intensity", "depth")]
    assert [m["class_weights"] for m in ensemble["members"]] == class_weights_from_val(vals)
    loaded = load_ensemble(tmp_path / "ensemble.yaml")
    assert [m.modality for m in loaded.members] == ["intensity", "depth"]
    before = (tmp_path / "depth" / "checkpoint.pt").stat().st_mtime_ns
    assert CliRunner().invoke(app, args).exit_code == 0
    assert (tmp_path / "depth" / "checkpoint.pt").stat().st_mtime_ns == before
    bad = CliRunner().invoke(app, ["train-2d", "--out", str(tmp_path)])
    assert bad.exit_code != 0 and "needs --ensemble FILE or at least one --modality" in str(bad.exception)


def test_trains_on_an_exported_pc2d_dataset(tmp_path, toy_scenes) -> None:
    from pc2d.errors import DataError
    from pc2d.models2d.data import scene_dirs
    from pc2d.pc2d_datasets import PC2DConfig, generate

    pc2d_cfg = load_config(PC2DConfig, ["tiny"], group="pc2d")
    for split in ("train", "val"):
        generate(scene_dirs(toy_scenes), tmp_path / "export", "depth", "common10", pc2d_cfg, split, progress=False)
    cfg = tiny_cfg("iterations=4", f"data.exported={tmp_path}/export")
    train_set, val_set = build_datasets(cfg, "depth", None)
    assert (len(train_set), len(val_set)) == (12, 8)  # 6 + 4 views per scene, two scenes
    result = train_model(cfg, "depth", train_set, val_set, tmp_path / "run", 11)
    assert len(result.losses) == 4 and 0.0 <= result.val["miou"] <= 1.0
    with pytest.raises(DataError, match="exported PC2D dataset has {'modality': 'depth'}"):
        build_datasets(cfg, "intensity", None)


def test_a_checkpoint_records_the_views_it_was_trained_on(tmp_path, toy_scenes) -> None:
    from pc2d.config import to_dict
    from pc2d.pc2d_datasets.config import PC2DConfig, view_settings

    cfg = tiny_cfg("iterations=1", "data.pc2d_overrides=[views.width=96,views.height=48]")
    train_set, _ = build_datasets(cfg, "intensity", toy_scenes)
    train_model(cfg, "intensity", train_set, None, tmp_path / "views", 11)
    views = read_checkpoint(tmp_path / "views" / "checkpoint.pt")["meta"]["views"]
    pc2d_cfg = load_config(PC2DConfig, ["tiny"], ["views.width=96", "views.height=48"], group="pc2d")
    assert views == view_settings(to_dict(pc2d_cfg)) and views["placement"]["width"] == 96
    train_model(tiny_cfg("iterations=1"), "intensity", Boxes(4, 0), None, tmp_path / "boxes", 5)
    assert read_checkpoint(tmp_path / "boxes" / "checkpoint.pt")["meta"]["views"] is None  # not PC2D views
