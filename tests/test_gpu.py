"""The GPU path (``pytest -m gpu``, on a CUDA machine): a few iterations of the paper presets' 2D and 3D training,
and the renderer, the fusion, the 3D forward and the evaluation on CUDA against the CPU on small inputs.

The default suite deselects these tests (marker ``gpu``); ``pytest -m gpu`` without CUDA skips them with the
reason. ``PC2D_GPU_TESTS_DEVICE=cpu pytest -m gpu`` runs the same code with the CPU as the "device", a dry run
of the test code itself on a machine without a GPU (it compares the CPU with itself).
"""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from pc2d.config import load_config

DEVICE = os.environ.get("PC2D_GPU_TESTS_DEVICE", "cuda")
pytestmark = [
    pytest.mark.gpu,
    pytest.mark.skipif(DEVICE.startswith("cuda") and not torch.cuda.is_available(),
                       reason="needs a CUDA device: torch.cuda.is_available() is False (run pytest -m gpu on a "
                              "GPU machine with a CUDA torch and spconv-cu12x)"),
]

TINY_M2F = {"num_queries": 8, "decoder_layers": 3, "feature_size": 32, "mask_feature_size": 32, "hidden_dim": 32,
            "encoder_layers": 1, "dim_feedforward": 64, "encoder_feedforward_dim": 64, "num_attention_heads": 2,
            "train_num_points": 1024}
TINY_SWIN = {"embed_dim": 16, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 2, 2], "window_size": 4}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    from toy_scene import write_toy_scene

    root = tmp_path_factory.mktemp("gpu_scenes")
    for seed in range(2):
        write_toy_scene(root, name=f"toy{seed}", seed=seed)
    return root


@pytest.fixture(scope="module")
def kitti(tmp_path_factory) -> Path:
    from test_models3d_train import write_toy

    return write_toy(tmp_path_factory.mktemp("gpu_kitti"), scans=4)


def test_renderer_is_bit_identical(scenes) -> None:
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.pseudo_label import inference_views
    from pc2d.render.zbuffer import render, to_tensor
    from pc2d.scenes.scene import Scene

    scene = Scene.load(scenes / "toy0")
    views = inference_views(scene, load_config(FusionConfig, ["paper"], ["counts.car=2", "counts.conic=2",
                                                                         "counts.top=1", "counts.bottom=1"],
                                               group="fusion"))
    points = np.array(scene.points, dtype=np.float32)  # a writable copy of the memory map
    for _, camera in views:
        cpu = render(to_tensor(points, "cpu"), camera, 2, 1.0, 30.0)
        dev = render(to_tensor(points, DEVICE), camera, 2, 1.0, 30.0)
        assert torch.equal(cpu.index, dev.index.cpu()) and torch.equal(cpu.depth, dev.depth.cpu())


def test_fusion_votes_are_equal(scenes, tmp_path) -> None:
    from pc2d.fusion import FusionConfig, OracleMember, pseudo_label_scene
    from pc2d.scenes.scene import Scene

    scene = Scene.load(scenes / "toy1")
    cfg = load_config(FusionConfig, ["paper"], ["counts.car=4", "counts.conic=4", "counts.top=2", "counts.bottom=2",
                                                "occlusion=zbuffer"], group="fusion")
    ensemble = SimpleNamespace(taxonomy="common10", members=[OracleMember("common10", noise=0.2)])
    cpu = pseudo_label_scene(scene, ensemble, cfg, "cpu")
    dev = pseudo_label_scene(scene, ensemble, cfg, DEVICE)
    assert np.array_equal(cpu.votes, dev.votes) and np.array_equal(cpu.label, dev.label)
    assert np.array_equal(cpu.seen, dev.seen)


def test_3d_forward_matches_the_cpu_within_tolerance() -> None:
    from pc2d.models3d.minkunet import MinkUNet
    from pc2d.models3d.voxelize import collate, make_sample

    torch.manual_seed(0)
    net = MinkUNet(4, 11, 16, (16, 32, 64, 64, 64, 64, 32, 32), (1, 2, 1, 1, 1, 1, 1, 1), layout="mmdet3d").eval()
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-10, 10, (20000, 3)).astype(np.float32)
    xyz[:, 2] *= 0.1
    batch = collate([make_sample(xyz, rng.random(len(xyz)).astype(np.float32), None, 0.2, "xyz_intensity", 11)])
    feats, coords = torch.from_numpy(batch["feats"]), torch.from_numpy(batch["coords"]).int()
    net.bk.prepare("cpu")
    with torch.no_grad():
        cpu = net(feats, coords, 1)
        net.to(DEVICE)
        net.bk.prepare(DEVICE)
        dev = net(feats.to(DEVICE), coords.to(DEVICE), 1).cpu()
    assert torch.allclose(cpu, dev, atol=1e-3, rtol=1e-3), float((cpu - dev).abs().max())


def test_paper_2d_training_runs_a_few_bf16_iterations(scenes, tmp_path) -> None:
    """The paper's 2D preset (pipeline, optimiser, amp auto: bf16 on CUDA), a tiny Mask2Former, 3 iterations."""
    from pc2d.models2d.config import Train2DConfig
    from pc2d.models2d.data import build_datasets
    from pc2d.runtime import autocast_dtype
    from pc2d.models2d.train import train_model

    cfg = load_config(Train2DConfig, ["paper"], ["iterations=3", "batch_size=2", "checkpoint_every=3",
                                                 "data.num_workers=0", "data.val_views=4", f"device={DEVICE}",
                                                 "model.backbone_pretrained=null", "data.pc2d_overrides=[length=16]"],
                      group="models2d")
    cfg.model.arch, cfg.model.backbone_arch = TINY_M2F, TINY_SWIN
    if DEVICE.startswith("cuda"):
        assert autocast_dtype(cfg.amp, torch.device(DEVICE)) in (torch.bfloat16, torch.float16)
    train, val = build_datasets(cfg, "depth", scenes)
    result = train_model(cfg, "depth", train, val, tmp_path / "m2d", 11)
    assert result.iteration == 3 and all(np.isfinite(result.losses)) and result.checkpoint.exists()


def test_paper_3d_training_and_evaluation_on_the_device(kitti, tmp_path) -> None:
    """The paper's MinkUNet34-w32 preset, 3 iterations; its predictions on the device equal the CPU's on
    nearly every point, and the evaluation scores them."""
    from pc2d.datasets.evaluate import evaluate
    from pc2d.models3d.checkpoint import load_minkunet
    from pc2d.models3d.config import Train3DConfig
    from pc2d.models3d.data import ScanSource
    from pc2d.models3d.predict import predict_dataset, predict_scan
    from pc2d.models3d.train import train_3d

    cfg = load_config(Train3DConfig, ["paper"], [f"data.root={kitti}", f"out={tmp_path / 'run'}", "iterations=3",
                                                 "data.split=all", "num_workers=0", f"device={DEVICE}",
                                                 "checkpoint_every=3"], group="models3d")
    checkpoint = train_3d(cfg, progress=False)
    model, _ = load_minkunet(checkpoint)
    source = ScanSource(cfg.data, require_labels=True)
    points = source.points(0)
    model.bk.prepare("cpu")
    cpu = predict_scan(model.cpu(), points, cfg)
    model.bk.prepare(DEVICE)
    dev = predict_scan(model.to(DEVICE), points, cfg)
    assert (cpu == dev).mean() > 0.999
    predict_dataset(checkpoint, cfg.data, tmp_path / "pred", device=DEVICE)
    report = evaluate("semantickitti", kitti, tmp_path / "pred", "common10", progress=False).report()
    assert report["num_scans"] == 4 and 0.0 <= report["miou"] <= 100.0
