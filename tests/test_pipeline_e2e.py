"""End to end on the tiny synthetic world: every stage runs, writes its artifacts and the report; a second
call skips finished stages; the ablation switches change what they claim to."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pc2d.config import load_config
from pc2d.errors import ConfigError
from pc2d.pipeline.config import ExperimentConfig

FAST = {
    "models2d": {"overrides": ["iterations=20", "data.val_views=4"]},
    "models3d": {"overrides": ["epochs=1", "finetune_iterations=4"]},
    "fusion": {"overrides": ["counts={car: 2, conic: 2, top: 1, bottom: 1}"]},
}


def tiny_config(*extra: str) -> ExperimentConfig:
    return load_config(ExperimentConfig, ["tiny", FAST], extra, group="experiments")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pc2d.pipeline.experiment import run_experiment

    out = tmp_path_factory.mktemp("e2e")
    run_experiment(tiny_config(), out)
    return out


def test_every_stage_writes_its_artifacts(tiny_run: Path) -> None:
    from pc2d.pipeline.experiment import needed_stages

    for stage in needed_stages(tiny_config()):
        assert (tiny_run / stage.name / "stage.json").exists(), stage.name
        assert json.loads((tiny_run / stage.name / "stage.json").read_text())["cpu_seconds"] >= 0
    assert (tiny_run / "train_2d" / "ensemble.yaml").exists()
    labels = list((tiny_run / "pseudo_label").glob("sequences/00/predictions/*.label"))
    assert len(labels) == 12  # one pseudo-label file per target training scan
    for fig in ("iou.png", "scene.png", "pc2d_views.png", "timings.png", "confusion.png"):
        assert (tiny_run / "report" / fig).stat().st_size > 1000, fig
    report = (tiny_run / "report.md").read_text()
    assert "![target scene](report/scene.png)" in report


def test_summary_has_every_method(tiny_run: Path) -> None:
    s = json.loads((tiny_run / "summary.json").read_text())
    assert set(s["methods"]) == {"source_only", "self_training", "pseudo_labels", "finetuned", "oracle"}
    classes = s["classes"]
    assert len(classes) == 10 and classes[0] == "car"
    for method, r in s["methods"].items():
        assert r["miou"] is None or 0.0 <= r["miou"] <= 100.0, method
        assert set(r["iou"]) == set(classes)
    assert {"simulate", "prepare", "train_2d", "pseudo_label", "finetuned"} <= set(s["timings_s"]) <= set(s["cpu_s"])
    assert set(s["val"]) == {"source_only", "self_training", "finetuned", "oracle"}  # scored on sequence 10
    assert set(s["train_labels"]) == {"pseudo_labels", "self_training_labels"}
    assert s["train_labels"]["pseudo_labels"] == s["methods"]["pseudo_labels"]
    assert set(s["source_val_miou_2d"]) == {"intensity", "depth", "normals"}
    for m, r in s["val"].items():  # the confusion matrix gives the IoUs (an ignore prediction is a miss)
        cm = np.asarray(r["confusion"])
        assert cm.shape == (11, 11) and cm[0].sum() == 0, m
        for k, c in enumerate(classes, 1):
            union = cm[k].sum() + cm[1:, k].sum() - cm[k, k]
            if union:
                assert r["iou"][c] == pytest.approx(100.0 * cm[k, k] / union, abs=1e-3), (m, c)


def test_seeds_sum_their_confusion_matrices() -> None:
    from pc2d.pipeline.seeds import confusion_sum

    assert confusion_sum([[[1, 2], [3, 4]], [[10, 20], [30, 40]]]) == [[11, 22], [33, 44]]
    assert confusion_sum([[[1]], None]) is None and confusion_sum([]) is None


def test_second_run_skips_finished_stages(tiny_run: Path) -> None:
    from pc2d.pipeline.experiment import run_experiment

    before = {p: p.stat().st_mtime_ns for p in tiny_run.glob("*/stage.json")}
    ctx = run_experiment(tiny_config(), tiny_run)
    after = {p: p.stat().st_mtime_ns for p in tiny_run.glob("*/stage.json")}
    assert before == after
    assert ctx.results["evaluate"]["methods"].keys() == json.loads(
        (tiny_run / "summary.json").read_text())["methods"].keys()


def test_stage_records_hold_absolute_paths_whatever_the_working_folder(tiny_run: Path, monkeypatch) -> None:
    """A run given as a relative folder records absolute paths: resumed or linked from elsewhere, they still hold."""
    from pc2d.pipeline.runner import Context

    monkeypatch.chdir(tiny_run.parent)
    assert Context(cfg=None, out=Path(tiny_run.name)).out == tiny_run.resolve()
    checkpoint = json.loads((tiny_run / "source_only" / "stage.json").read_text())["result"]["checkpoint"]
    assert Path(checkpoint).is_absolute() and Path(checkpoint).is_file()


def test_ablation_switches(tiny_run: Path) -> None:
    from pc2d.pipeline.ablation import stage_fusion_overrides
    from pc2d.pipeline.experiment import fusion_config
    from pc2d.pipeline.runner import Context

    ctx = Context(cfg=tiny_config(), out=tiny_run)
    cfgs = {s: fusion_config(ctx, stage_fusion_overrides(ctx, s)) for s in "abcde"}
    total = sum(cfgs["e"].counts.values())
    for s in "abc":  # car views only, same number of views
        assert cfgs[s].counts["car"] == total and sum(cfgs[s].counts.values()) == total
    assert cfgs["b"].occlusion == "none" and cfgs["c"].occlusion == cfgs["e"].occlusion != "none"
    assert cfgs["d"].counts == cfgs["e"].counts
    demo = Context(cfg=load_config(ExperimentConfig, ["demo"], group="experiments"), out=tiny_run)
    assert fusion_config(demo).prior_weight > 0  # the demo's vote has a 3D prior; the paper's ablation has none
    assert all(fusion_config(demo, stage_fusion_overrides(demo, s)).prior_weight == 0 for s in "abcde")


def test_ablation_table(tiny_run: Path) -> None:
    from pc2d.pipeline.ablation import run_ablation

    from pc2d.models2d.checkpoint import load_segmenter

    rows = run_ablation(tiny_config("ablation.stages=[a,b,c,e]"), tiny_run)
    assert list(rows) == ["a", "b", "c", "e"]
    camera, meta = load_segmenter(tiny_run / "ablation" / "a_camera_model" / "checkpoint.pt")  # the models2d trainer's
    assert (meta["modality"], meta["iteration"], camera.num_classes) == ("rgb", 20, 11)
    assert all(r["miou"] is None or 0 <= r["miou"] <= 100 for r in rows.values())
    # with the occlusion test off, occluded points take votes too: more (point, view) pairs than with it on
    views = {s: sum(int(np.load(p).sum()) for p in (tiny_run / "ablation" / s).glob("scenes/*/seen.npy"))
             for s in ("b", "c")}
    assert views["b"] > views["c"] > 0


def test_ablation_on_the_first_scenes_with_a_given_camera_model(tiny_run: Path, tmp_path: Path) -> None:
    """The paper's subset (the first N target scenes) and a camera-image model from elsewhere for stage (a)."""
    import shutil

    from pc2d.pipeline.ablation import run_ablation

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("ablation", "score_*", "evaluate", "report"))
    camera = sorted((run / "train_2d").rglob("checkpoint.pt"))[0]  # any 2D checkpoint of the taxonomy
    rows = run_ablation(tiny_config("ablation.stages=[a,b]", "ablation.max_scenes=1",
                                    f"ablation.camera_model={camera}"), run)
    scenes = sorted((run / "prepare" / "target").glob("*/meta.json"))
    assert len(scenes) >= 2
    first = json.loads(scenes[0].read_text())
    for stage in ("a", "b"):
        assert [p.name for p in (run / "ablation" / stage / "scenes").iterdir()] == [first["name"]]
        assert rows[stage]["num_scans"] == len(first["scans"])
    assert not (run / "ablation" / "a_camera_model").exists()  # the given model, none trained


@pytest.mark.parametrize("render", ["rgb", "intensity"])
def test_ablation_base_from_a_cityscapes_transformers_model(tiny_run: Path, tmp_path: Path, render: str) -> None:
    """Stage (a) from an off-the-shelf Cityscapes model (a save_pretrained folder) mapped to the taxonomy, shown
    camera colours or intensity renders."""
    import shutil

    from pc2d.pipeline.ablation import run_ablation
    from test_models2d_mapped import save_cityscapes_segformer

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("ablation", "score_*", "evaluate", "report"))
    model = save_cityscapes_segformer(tmp_path / "cityscapes")
    rows = run_ablation(tiny_config("ablation.stages=[a]", "ablation.max_scenes=1", f"ablation.camera_model={model}",
                                    "ablation.camera_classes=cityscapes", f"ablation.camera_render={render}"), run)
    assert list(rows) == ["a"] and rows["a"]["num_scans"] > 0
    assert rows["a"]["miou"] is None or 0 <= rows["a"]["miou"] <= 100
    assert len(list((run / "ablation" / "a").glob("sequences/*/predictions/*.label"))) == rows["a"]["num_scans"]
    assert (run / "ablation" / "scenes_rgb").exists() == (render == "rgb")  # intensity: the target's own scenes
    assert not (run / "ablation" / "a_camera_model").exists()


def test_a_missing_camera_model_is_a_clear_error(tiny_run: Path, tmp_path: Path) -> None:
    from pc2d.errors import DataError
    from pc2d.pipeline.ablation import camera_model
    from pc2d.pipeline.runner import Context

    ctx = Context(cfg=tiny_config(f"ablation.camera_model={tmp_path / 'none.pt'}"), out=tiny_run)
    with pytest.raises(DataError, match="no such 2D checkpoint"):
        camera_model(ctx)


def test_gap_share_and_its_sentence_say_when_the_method_loses_to_source_only() -> None:
    from pc2d.report.experiment import gap_closed, gap_sentence

    def methods(source_only: float, finetuned: float, oracle: float) -> dict:
        return {"source_only": {"miou": source_only}, "finetuned": {"miou": finetuned}, "oracle": {"miou": oracle}}

    assert gap_closed(methods(10.0, 15.0, 30.0)) == pytest.approx(25.0)
    assert gap_sentence(25.0) == "The method closes 25% of the source-only -> oracle gap."
    lost = gap_closed(methods(22.4, 19.2, 44.0))
    assert lost == pytest.approx(-14.81, abs=0.01)
    assert gap_sentence(lost) == "The method falls below source-only (by 15% of the source-only -> oracle gap)."
    assert gap_closed(methods(10.0, 12.0, 10.0)) is None  # no gap to close


def test_oracle_follows_the_methods_schedule(tiny_run: Path) -> None:
    """The oracle starts from the source model and trains as long as the fine-tuning does."""
    oracle = json.loads((tiny_run / "oracle" / "config.json").read_text())
    finetuned = json.loads((tiny_run / "finetuned" / "config.json").read_text())
    assert oracle["init"] == finetuned["init"] == str(tiny_run / "source_only" / "model.pt")
    assert oracle["finetune_iterations"] == finetuned["finetune_iterations"]


def _outputs(run: Path) -> dict[str, bytes]:
    """Every file the method and its baselines wrote before evaluation (labels, votes, model weights)."""
    files = {str(p.relative_to(run)): p.read_bytes() for stage in ("pseudo_label",)
             for p in sorted((run / stage).rglob("*")) if p.is_file() and p.suffix in (".npy", ".label")}
    for stage in ("source_only", "finetuned", "self_training", "oracle"):
        state = torch.load(run / stage / "model.pt", weights_only=True)["model"]
        files[stage] = b"".join(v.numpy().tobytes() for v in state.values())
    return files


def test_runs_are_bit_identical_and_never_read_the_test_labels(tiny_run: Path, tmp_path: Path) -> None:
    """A second run of the same config, whose target test sequence has no labels until the models are scored,
    writes the same pseudo-labels and models bit for bit (no training or selection reads the test labels), then
    the same summary."""
    import shutil

    from pc2d.pipeline.experiment import MODEL_METHODS, needed_stages, run_experiment, score_name
    from pc2d.pipeline.runner import Context, run_stages

    scoring = {"evaluate", "report", *map(score_name, MODEL_METHODS)}
    cfg = tiny_config()
    stages = needed_stages(cfg)
    ctx = run_stages(stages[:1], Context(cfg=cfg, out=tmp_path))  # simulate
    labels = tmp_path / "simulate" / "target" / "sequences" / "08" / "labels"
    shutil.rmtree(labels)
    run_stages([s for s in stages if s.name not in scoring], ctx)
    assert _outputs(tmp_path) == _outputs(tiny_run)
    shutil.copytree(tiny_run / "simulate" / "target" / "sequences" / "08" / "labels", labels)
    run_experiment(cfg, tmp_path)
    assert _scores(tmp_path) == _scores(tiny_run)


def _scores(run: Path) -> dict:
    """A run's summary without its times."""
    s = json.loads((run / "summary.json").read_text())
    return {k: v for k, v in s.items() if k not in ("timings_s", "cpu_s", "wall_s", "spans_s")}


def test_stages_side_by_side_write_the_same_outputs_and_scores(tiny_run: Path, tmp_path: Path) -> None:
    """``jobs=2`` (``pc2d demo``'s default) runs independent stages side by side, each in its own process: the same
    pseudo-labels and model weights bit for bit, the same scores, and a wall time below the stages' sum."""
    from pc2d.pipeline.experiment import run_experiment

    run_experiment(tiny_config(), tmp_path, jobs=2)
    assert _outputs(tmp_path) == _outputs(tiny_run)
    assert _scores(tmp_path) == _scores(tiny_run)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["wall_s"] < sum(s["timings_s"].values())
    assert (tmp_path / "train_2d" / "log.txt").stat().st_size > 0


def test_oracle_labels_through_the_pipeline_are_exact_and_teach_more_than_random_labels(tiny_run: Path,
                                                                                       tmp_path: Path) -> None:
    """A perfect 2D ensemble (the rendered ground truth) gives pseudo-labels that are right on most points a view
    saw (88 mIoU measured: the tiny preset's 64x32-pixel views spread each label over neighbouring points); fine-
    tuning the source model on them beats fine-tuning it on random labels of the same points."""
    from types import SimpleNamespace

    from pc2d.fusion import OracleMember
    from pc2d.fusion.outputs import load_result
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.metrics import ConfusionMatrix
    from pc2d.models3d.data import ScanSource
    from pc2d.models3d.train import train_3d
    from pc2d.pipeline.experiment import _predict, _score, fusion_config, train3d_config
    from pc2d.pipeline.runner import Context
    from pc2d.scenes.scene import Scene
    from pc2d.taxonomy import get_mapping

    cfg = tiny_config("models3d.overrides=[finetune_iterations=40]",
                      f"target.root={tiny_run / 'simulate' / 'target'}")
    ctx = Context(cfg=cfg, out=tmp_path)  # reads the tiny run's target world, writes only under tmp_path
    scenes = find_scenes(tiny_run / "prepare" / "target")
    ensemble = SimpleNamespace(taxonomy="common10", members=[OracleMember("common10")])
    oracle = tmp_path / "oracle_tree"
    at_128x64 = ["placement.width=128", "placement.height=64"]  # the oracle records no trained view size
    pseudo_label_scenes(scenes, ensemble, fusion_config(ctx, ["confidence=share", *at_128x64]), oracle,
                        progress=False)
    cm = ConfusionMatrix(11)
    for path in scenes:
        scene, result = Scene.load(path), load_result(oracle, Path(path).name)
        seen = np.asarray(result.seen) > 0
        gt = get_mapping("semantickitti", "common10")(np.asarray(scene.labels), "ignore")
        cm.update(gt[seen], np.asarray(result.label)[seen])
    assert cm.scores()["miou"] > 0.85

    random_tree = tmp_path / "random_tree"
    base = train3d_config(ctx, "target", tmp_path / "x", labels="gt")
    source = ScanSource(base.data, require_labels=False)
    rng = np.random.default_rng(0)
    for i in range(len(source)):
        source.write_labels(i, rng.integers(1, 11, len(source.points(i))), random_tree, "train")
    val = {}
    for name, tree in (("oracle_labels", oracle), ("random_labels", random_tree)):
        run = train3d_config(ctx, "target", tmp_path / name, labels=str(tree),
                             init=str(tiny_run / "source_only" / "model.pt"))
        ctx.results[name] = {"checkpoint": str(train_3d(run, progress=False))}
        val[name] = _score(ctx, _predict(ctx, name, "val"), "val")["miou"]
    assert val["oracle_labels"] > val["random_labels"] + 5.0, val


def test_the_prior_is_the_3d_models_prediction_of_every_scan_at_the_scene_points(tiny_run: Path) -> None:
    from pc2d.formats import get_format
    from pc2d.fusion.prior import load_prior_model, scene_prior
    from pc2d.models3d.predict import predict_scans
    from pc2d.scenes.scene import Scene, scene_folders

    scene = Scene.load(scene_folders(tiny_run / "prepare" / "target")[0])
    model, cfg = load_prior_model(tiny_run / "source_only" / "model.pt", "common10", torch.device("cpu"))
    prior = scene_prior(scene, model, cfg)
    assert prior.shape == (scene.num_points, 11) and torch.all(prior[:, 0] == 0)
    assert torch.allclose(prior.sum(1), torch.ones(scene.num_points))
    native = get_format(scene.dataset).open(scene.meta["source_root"])
    scans = native.scans(str(scene.meta["sequence"]))
    for i in (0, len(scene.scans) - 1):  # scan by scan, alone: the same distributions at the scene's points
        scan = next(s for s in scans if s.frame == scene.scans[i])
        (_, probs), = predict_scans(model, [(0, native.points(scan))], cfg.data)
        sel = np.asarray(scene.scan_index) == i
        expected = probs[torch.from_numpy(np.asarray(scene.point_index)[sel].astype(np.int64))]
        assert torch.allclose(prior[torch.from_numpy(sel)][:, 1:], expected, atol=1e-5)
    with pytest.raises(ConfigError, match="predicts the common10 classes"):
        load_prior_model(tiny_run / "source_only" / "model.pt", "sk19", torch.device("cpu"))


def test_pseudo_labels_with_the_prior_are_the_mixed_argmax(tiny_run: Path, tmp_path: Path) -> None:
    from pc2d.config import load_config
    from pc2d.fusion.config import FusionConfig
    from pc2d.fusion.prior import load_prior_model, mix_prior, scene_prior
    from pc2d.fusion.run import find_scenes, pseudo_label_scenes
    from pc2d.fusion.voting import normalised
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.scenes.scene import Scene

    checkpoint = str(tiny_run / "source_only" / "model.pt")
    cfg = load_config(FusionConfig, ["tiny"], ["counts={car: 2, conic: 2, top: 1, bottom: 1}", "prior_weight=0.5",
                                               f"prior_checkpoint={checkpoint}"], group="fusion")
    scenes = find_scenes(tiny_run / "prepare" / "target")[:1]
    ensemble = load_ensemble(tiny_run / "train_2d" / "ensemble.yaml", "cpu")
    pseudo_label_scenes(scenes, ensemble, cfg, tmp_path, progress=False)
    record = json.loads((tmp_path / "pseudo_label.json").read_text())["fingerprint"]
    assert len(record["prior_sha256"]) == 64
    out = tmp_path / "scenes" / Path(scenes[0]).name
    scores, label = np.load(out / "scores.npy"), np.load(out / "label.npy")
    prior = scene_prior(Scene.load(scenes[0]), *load_prior_model(checkpoint, "common10", torch.device("cpu")))
    mixed = mix_prior(normalised(torch.from_numpy(scores)), prior, 0.5)
    seen = np.load(out / "seen.npy") > 0
    assert seen.any() and np.array_equal(label[seen], mixed.argmax(1).numpy()[seen])
    assert not np.array_equal(label, np.load(tiny_run / "pseudo_label" / "scenes" / Path(scenes[0]).name
                                             / "label.npy"))  # the prior changed some labels
    with pytest.raises(ConfigError, match="needs fusion.prior_checkpoint"):
        pseudo_label_scenes(scenes, ensemble, load_config(FusionConfig, ["tiny"], ["prior_weight=0.5"],
                                                          group="fusion"), tmp_path / "x", progress=False)
    with pytest.raises(ConfigError, match=r"prior_weight must be in \[0, 1\)"):
        load_config(FusionConfig, ["tiny"], ["prior_weight=1"], group="fusion")


def test_the_experiment_device_reaches_every_stage_config(tmp_path: Path) -> None:
    from pc2d.pipeline.experiment import train2d_config, train3d_config
    from pc2d.pipeline.runner import Context

    ctx = Context(cfg=tiny_config(), out=tmp_path, device="cuda:1")  # configs only: nothing runs on it
    assert train2d_config(ctx).device == "cuda:1"
    assert train3d_config(ctx, "target", tmp_path / "x").device == "cuda:1"


def test_only_the_members_that_vote_are_trained(tmp_path: Path) -> None:
    """The demo's vote leaves depth out (fusion/demo), so its depth member is not trained; where the fusion
    names no voters (tiny) every modality of ``models2d`` is."""
    from pc2d.pipeline.experiment import trained_modalities
    from pc2d.pipeline.runner import Context

    demo = load_config(ExperimentConfig, ["demo"], group="experiments")
    assert demo.models2d.modalities == ["intensity", "depth", "normals"]
    assert trained_modalities(Context(cfg=demo, out=tmp_path)) == ["intensity", "normals"]
    assert trained_modalities(Context(cfg=tiny_config(), out=tmp_path)) == ["intensity", "depth", "normals"]
    voting = {"fusion": {"overrides": ["modalities=[normals,intensity]"]}}
    voters = load_config(ExperimentConfig, ["tiny", FAST, voting], group="experiments")
    assert trained_modalities(Context(cfg=voters, out=tmp_path)) == ["intensity", "normals"]


def test_an_interrupted_3d_stage_resumes_where_it_stopped(tiny_run: Path, tmp_path: Path) -> None:
    """A fine-tuning cut short (as by Ctrl-C after a checkpoint) is continued by the next run of the experiment,
    not refused for its ``last.pt`` nor started over, and ends with the uninterrupted run's weights; ``--force``
    starts it over."""
    import shutil
    from dataclasses import replace

    import torch

    from pc2d.models3d.train import train_3d
    from pc2d.pipeline.experiment import needed_stages, resume_3d, run_experiment
    from pc2d.pipeline.layout import train3d_config
    from pc2d.pipeline.runner import Context, skip_finished

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    shutil.rmtree(run / "finetuned")
    ctx = Context(cfg=tiny_config(), out=run)
    skip_finished(needed_stages(ctx.cfg), ctx)
    cfg = train3d_config(ctx, "target", ctx.stage_dir("finetuned"), labels=ctx.results["pseudo_label"]["root"],
                         init=ctx.results["source_only"]["checkpoint"], mix_source=True)
    cut = train_3d(replace(cfg, stop_at=2), progress=False)
    assert cut.name == "last.pt" and torch.load(cut, weights_only=True)["iteration"] == 2
    assert resume_3d(ctx, "finetuned", cfg)
    run_experiment(tiny_config(), run)
    straight = torch.load(tiny_run / "finetuned" / "model.pt", weights_only=True)["model"]
    resumed = torch.load(run / "finetuned" / "model.pt", weights_only=True)["model"]
    assert all(torch.allclose(straight[k].float(), resumed[k].float(), atol=1e-6) for k in straight)
    forced = Context(cfg=ctx.cfg, out=run, force=frozenset({"finetuned"}))
    assert not resume_3d(forced, "finetuned", cfg)
    assert not (run / "finetuned" / "last.pt").exists() and not (run / "finetuned" / "model.pt").exists()


def test_fine_tuning_on_distributions_gets_them_from_the_pseudo_labelling(tiny_run: Path, tmp_path: Path) -> None:
    """models3d data.pseudo_target=distribution: the experiment's pseudo-labelling writes each scan's fused
    distributions (argmax: the pseudo-label), the fine-tuning trains on them; the self-training baseline, whose
    labels have none, keeps its labels."""
    import shutil

    from pc2d.models3d.data import ScanSource, TrainBatches
    from pc2d.pipeline.experiment import STAGES
    from pc2d.pipeline.layout import train3d_config
    from pc2d.pipeline.runner import Context, run_stages

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    cfg = tiny_config("models3d.overrides=[epochs=1,finetune_iterations=4,data.pseudo_target=distribution]")
    chain = [s for s in STAGES if s.name in ("simulate", "prepare", "source_only", "train_2d", "pseudo_label",
                                             "finetuned", "self_training")]
    # self-training would stop at its own labels' missing distributions if the setting reached it
    ctx = run_stages(chain, Context(cfg=cfg, out=run), force=["pseudo_label", "finetuned", "self_training"])
    labels = sorted((run / "pseudo_label").glob("sequences/00/predictions/*.label"))
    dists = sorted((run / "pseudo_label").glob("sequences/00/pseudo_distribution/*.npy"))
    assert len(dists) == len(labels) == 12
    internal = np.load(str(dists[0]).replace("pseudo_distribution", "pseudo_internal"))
    dist = np.load(dists[0])
    labelled = internal > 0
    at_label = dist[labelled, internal[labelled]].astype(np.float32)
    assert labelled.any() and np.all(at_label >= dist[labelled].max(1) - 1e-3)  # the argmax, to float16's rounding
    ft = train3d_config(ctx, "target", run / "finetuned", labels=ctx.results["pseudo_label"]["root"],
                        init=ctx.results["source_only"]["checkpoint"])
    assert torch.load(run / "finetuned" / "model.pt", weights_only=True)["config"]["data"]["pseudo_target"] == \
        "distribution"
    batch = TrainBatches(ScanSource(ft.data, require_labels=True), ft)[0]
    assert batch["targets"].shape == (len(batch["labels"]), 11)
    assert np.allclose(batch["targets"][batch["labels"] > 0].sum(1), 1.0, atol=1e-5)
