"""`pc2d pseudo-label` on the synthetic world: prepared scenes in, native pseudo-labels out, `evaluate` reads them."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from pc2d.config import load_config
from pc2d.fusion import FusionConfig, OracleMember
from pc2d.fusion.outputs import load_result
from pc2d.fusion.run import pseudo_label_scenes, voting_members
from pc2d.scenes.config import PrepareConfig
from pc2d.scenes.prepare import prepare_dataset
from pc2d.scenes.scene import Scene


def prepared(dataset: str, root: Path, out: Path, **kw) -> list[Path]:
    cfg = load_config(PrepareConfig, ["tiny"], group="scenes")
    cfg.dataset, cfg.root, cfg.out = dataset, str(root), str(out)
    for k, v in kw.items():
        setattr(cfg, k, v)
    return prepare_dataset(cfg, progress=False)


@pytest.fixture(scope="module")
def sk_scenes(sk_tiny, tmp_path_factory) -> list[Path]:
    return prepared("semantickitti", sk_tiny, tmp_path_factory.mktemp("sk_scenes"), scans_per_scene=6)


def fusion_cfg(**kw) -> FusionConfig:
    """The tiny preset at 128x64 (the oracle records no trained view size)."""
    kw = {"placement.width": 128, "placement.height": 64, **kw}
    return load_config(FusionConfig, ["tiny"], [f"{k}={v}" for k, v in kw.items()], group="fusion")


def oracle() -> SimpleNamespace:
    return SimpleNamespace(taxonomy="common10", members=[OracleMember("common10")])


def test_oracle_pseudo_labels_of_the_world_are_right_where_seen(sk_tiny, sk_scenes, tmp_path) -> None:
    from pc2d.datasets.evaluate import evaluate

    cfg = fusion_cfg(occlusion="mesh", **{"render.image_point_size": 1})
    pseudo_label_scenes(sk_scenes, oracle(), cfg, tmp_path, progress=False)
    ev = evaluate("semantickitti", sk_tiny, tmp_path, "common10", progress=False)
    assert ev.num_scans == 12
    m = ev.confusion.matrix
    # Where surfaces of two classes touch (wheels on the road, kerbs) points within delta of each other share
    # pixels, so a perfect 2D model still leaves a few wrong votes; everything else seen is right.
    assert np.trace(m[1:, 1:]) / m[:, 1:].sum() > 0.95
    assert m[1:, 1:].sum() / m[1:].sum() > 0.5  # most labelled points are seen


def test_nuscenes_world_pseudo_labels_read_back_through_the_devkit(ns_tiny, tmp_path) -> None:
    from pc2d.datasets.evaluate import evaluate

    scenes = prepared("nuscenes", ns_tiny, tmp_path / "scenes")
    pseudo_label_scenes(scenes, oracle(), fusion_cfg(**{"render.image_point_size": 1}), tmp_path / "out",
                        progress=False)
    ev = evaluate("nuscenes", ns_tiny, tmp_path / "out", "common10", progress=False)
    assert ev.num_scans == 3  # the key frames
    m = ev.confusion.matrix
    assert np.trace(m[1:, 1:]) / m[:, 1:].sum() > 0.95


def two_member_ensemble(folder: Path) -> Path:
    """An ensemble file of two tiny random SegFormers (intensity, depth), weights 0.5 each."""
    from pc2d.models2d.checkpoint import save_checkpoint
    from pc2d.models2d.config import Model2DConfig
    from pc2d.models2d.ensemble import MemberSpec, write_ensemble_file
    from pc2d.models2d.zoo import build_segmenter

    mcfg = Model2DConfig(arch={"hidden_sizes": [8, 16, 32, 64], "depths": [1, 1, 1, 1],
                               "num_attention_heads": [1, 1, 2, 2], "decoder_hidden_size": 32})
    specs = []
    for modality in ("intensity", "depth"):
        save_checkpoint(folder / f"{modality}.pt", build_segmenter(mcfg, 11), {"modality": modality})
        specs.append(MemberSpec(modality, checkpoint=str(folder / f"{modality}.pt"), weight=0.5))
    write_ensemble_file(folder / "ensemble.yaml", "common10", specs)
    return folder / "ensemble.yaml"


def test_cli_runs_a_real_two_member_ensemble(sk_scenes, tmp_path) -> None:
    from pc2d.cli import app

    ensemble = two_member_ensemble(tmp_path)
    args = ["pseudo-label", "--scenes", str(sk_scenes[0]), "--ensemble", str(ensemble),
            "--out", str(tmp_path / "out"), "--preset", "tiny", "--quiet", "counts.car=2", "counts.conic=0",
            "placement.width=128", "placement.height=64"]  # checkpoints written by hand: no trained view size
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "labelled 1 scene(s)" in r.output
    res = load_result(tmp_path / "out", Scene.load(sk_scenes[0]).name)
    assert res.votes.sum() == 2 * res.seen.sum()  # two members vote in every view that sees a point
    np.testing.assert_allclose(res.scores.sum(1), res.seen.astype(np.float32), rtol=1e-4)  # weights 0.5 + 0.5
    assert len(list((tmp_path / "out" / "sequences" / "00" / "predictions").glob("*.label"))) == 6
    r = CliRunner().invoke(app, args)
    assert "labelled 0 scene(s)" in r.output  # resume: nothing left to do


def test_bf16_inference_on_the_cpu_keeps_the_fp32_scores_within_bf16_rounding(sk_scenes, tmp_path) -> None:
    from pc2d.fusion.pseudo_label import pseudo_label_scene
    from pc2d.models2d.ensemble import load_ensemble

    ensemble = load_ensemble(two_member_ensemble(tmp_path), "cpu")
    scene = Scene.load(sk_scenes[0])
    res = {amp: pseudo_label_scene(scene, ensemble, fusion_cfg(amp=amp, **{"counts.car": 2, "counts.conic": 0}))
           for amp in ("none", "bf16")}
    fp32, bf16 = res["none"].scores, res["bf16"].scores
    assert bf16.dtype == np.float32
    np.testing.assert_array_equal(res["bf16"].seen, res["none"].seen)  # precision changes scores, not geometry
    assert np.abs(bf16 - fp32).max() > 0  # autocast did run in bf16 ...
    np.testing.assert_allclose(bf16, fp32, atol=0.02 * max(1, int(res["none"].seen.max())))  # ... within rounding


def test_the_fusion_shows_the_ensemble_the_views_it_was_trained_on(tmp_path) -> None:
    from pc2d.config import to_dict
    from pc2d.errors import ConfigError
    from pc2d.fusion.pseudo_label import with_trained_views
    from pc2d.models2d.checkpoint import read_checkpoint, save_checkpoint
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.pc2d_datasets.config import PC2DConfig, view_settings

    trained = view_settings(to_dict(load_config(PC2DConfig, ["tiny"], group="pc2d")))
    assert trained["placement"] == {"width": 64, "height": 32, "hfov_deg": 90.0}
    path = two_member_ensemble(tmp_path)
    for modality in ("intensity", "depth"):  # as `pc2d train-2d` records them
        record = read_checkpoint(tmp_path / f"{modality}.pt")
        save_checkpoint(tmp_path / f"{modality}.pt", model_of(record), {**record["meta"], "views": trained})
    ensemble = load_ensemble(path, "cpu")
    assert all(m.views == trained for m in ensemble.members)
    cfg = with_trained_views(load_config(FusionConfig, ["tiny"], group="fusion"), ensemble)
    assert cfg.placement == trained["placement"] and cfg.render["image_point_size"] == 2
    with pytest.raises(ConfigError, match="fusion.placement.width=128, but the 2D ensemble was trained on views "
                                          "with width=64"):
        with_trained_views(fusion_cfg(), ensemble)
    ensemble.members[1].views = {**trained, "placement": {**trained["placement"], "width": 96}}
    with pytest.raises(ConfigError, match="members were trained on different views"):
        with_trained_views(load_config(FusionConfig), ensemble)
    assert with_trained_views(fusion_cfg(), oracle()) == fusion_cfg()  # an oracle records none


def model_of(record: dict):  # type: ignore[no-untyped-def]
    from pc2d.models2d.checkpoint import model_from_record

    return model_from_record(record, "checkpoint")


def test_a_checkpoint_without_recorded_views_gives_those_its_config_names(tmp_path) -> None:
    from pc2d.config import to_dict
    from pc2d.models2d.checkpoint import read_checkpoint, save_checkpoint
    from pc2d.models2d.config import Train2DConfig
    from pc2d.models2d.ensemble import load_ensemble
    from pc2d.pc2d_datasets.config import PC2DConfig, view_settings

    path = two_member_ensemble(tmp_path)
    run = to_dict(load_config(Train2DConfig, ["demo"], group="models2d"))  # written before views were recorded
    for modality in ("intensity", "depth"):
        record = read_checkpoint(tmp_path / f"{modality}.pt")
        save_checkpoint(tmp_path / f"{modality}.pt", model_of(record), {**record["meta"], "train_config": run})
    views = view_settings(to_dict(load_config(PC2DConfig, ["demo"], group="pc2d")))
    assert (views["placement"]["width"], views["placement"]["height"]) == (256, 128)  # the demo preset's views
    assert all(m.views == views for m in load_ensemble(path, "cpu").members)


def test_only_the_chosen_modalities_vote(sk_scenes, tmp_path) -> None:
    """fusion.modalities leaves a member out of the vote: with the noisy member left out the labels are the
    oracle's alone, bit for bit; an unknown modality is a ConfigError that names the ensemble's members."""
    from pc2d.errors import ConfigError

    noisy = OracleMember("common10", noise=1.0, block=4, seed=3)
    noisy.modality = "noisy"
    both = SimpleNamespace(taxonomy="common10", members=[OracleMember("common10"), noisy])
    scenes = sk_scenes[:1]
    pseudo_label_scenes(scenes, oracle(), fusion_cfg(), tmp_path / "alone", progress=False)
    pseudo_label_scenes(scenes, both, fusion_cfg(modalities="[oracle]"), tmp_path / "chosen", progress=False)
    pseudo_label_scenes(scenes, both, fusion_cfg(), tmp_path / "all", progress=False)
    name = Scene.load(scenes[0]).name
    alone, chosen, every = (load_result(tmp_path / d, name).label for d in ("alone", "chosen", "all"))
    assert np.array_equal(chosen, alone) and not np.array_equal(every, alone)
    with pytest.raises(ConfigError, match=r"\['depth'\] not in the 2D ensemble .*'oracle', 'noisy'"):
        pseudo_label_scenes(scenes, both, fusion_cfg(modalities="[depth]"), tmp_path / "bad", progress=False)


def test_left_out_members_give_their_class_weights_back_to_the_voters() -> None:
    """With depth left out of the vote, each class's weights sum to the two voters again, in the voters' ratio:
    the weights that ``class_weights_from_val`` gives the voters' validation IoUs alone (the ensemble file is
    not changed)."""
    from pc2d.models2d.ensemble import class_weights_from_val

    ious = {"intensity": [None, 0.2, 0.0, 0.6], "depth": [None, 0.6, 0.0, 0.0], "normals": [None, 0.2, 0.3, 0.0]}
    weights = class_weights_from_val(list(ious.values()))  # [1, .6, 0, 3], [1, 1.8, 0, 0], [1, .6, 3, 0]
    members = [SimpleNamespace(modality=m, weight=1.0, class_weights=w) for m, w in zip(ious, weights)]
    ensemble = SimpleNamespace(taxonomy="common10", members=members)
    chosen = voting_members(ensemble, fusion_cfg(modalities="[intensity,normals]"))
    assert [m.class_weights for m in chosen.members] == [[1.0, 1.0, 0.0, 2.0], [1.0, 1.0, 2.0, 0.0]]
    assert [m.class_weights for m in chosen.members] == class_weights_from_val([ious["intensity"], ious["normals"]])
    assert [m.class_weights for m in ensemble.members] == weights
    assert voting_members(ensemble, fusion_cfg()).members == members  # everyone votes: the weights as trained
