"""The 3D prior of the fusion (``fusion.prior_weight``, beyond the paper): the mixing rule on exact values and the
stage order that gives the pseudo-labels the source model (the prior on the tiny experiment's scenes and its
wiring through ``pc2d pseudo-label``: ``test_pipeline_e2e.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pc2d.errors import ConfigError
from pc2d.fusion.prior import mix_prior
from test_pipeline_e2e import tiny_config


def test_the_prior_re_ranks_the_foreground_and_keeps_class_0_and_unseen_points() -> None:
    vote = torch.tensor([[0.2, 0.5, 0.3], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    prior = torch.tensor([[0.0, 0.1, 0.9], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5]])
    mixed = mix_prior(vote, prior, 0.5)
    # class 0 keeps the vote's 0.2; classes 1, 2: 0.5 * vote + 0.5 * 0.8 * prior
    assert mixed.tolist()[0] == pytest.approx([0.2, 0.25 + 0.04, 0.15 + 0.36])
    assert mixed[1].tolist() == [0.0, 0.0, 0.0]  # unseen: still unseen
    assert mixed[2].tolist() == [1.0, 0.0, 0.0]  # all background: the prior has nothing to re-rank
    assert torch.equal(mix_prior(vote, prior, 0.0), vote)


def test_finalize_takes_the_prior_only_when_weighted() -> None:
    from pc2d.fusion.voting import Accumulator, finalize

    acc = Accumulator(2, 3, "cpu")
    acc.add(torch.tensor([0, 1]), torch.tensor([0, 1]), torch.tensor([[0.1, 0.6, 0.3], [0.0, 0.0, 1.0]]),
            [torch.tensor([1, 2])])
    prior = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    points = np.zeros((2, 3), np.float32)
    assert finalize(acc, points).label.tolist() == [1, 2]
    assert finalize(acc, points, prior=prior, prior_weight=0.0).label.tolist() == [1, 2]
    assert finalize(acc, points, prior=prior, prior_weight=0.1).label.tolist() == [1, 2]  # 0.54 vs 0.27 + 0.09
    assert finalize(acc, points, prior=prior, prior_weight=0.6).label.tolist() == [2, 1]  # 0.24 vs 0.66; 0.6 vs 0.4
    out = finalize(acc, points, prior=prior, prior_weight=0.6)
    assert out.confidence.tolist() == pytest.approx([0.12 + 0.54, 0.6])
    assert out.scores.tolist() == acc.scores.tolist()  # the stored scores stay the 2D vote's


def test_the_source_model_is_trained_before_the_pseudo_labels_that_may_use_it() -> None:
    from pc2d.pipeline.experiment import needed_stages

    names = [s.name for s in needed_stages(tiny_config())]
    assert names.index("source_only") < names.index("pseudo_label")
    only_labels = [s.name for s in needed_stages(tiny_config("methods=[pseudo_labels]"))]
    assert "source_only" not in only_labels
    with_prior = tiny_config("methods=[pseudo_labels]", "fusion.overrides=[prior_weight=0.5]")
    assert "source_only" in [s.name for s in needed_stages(with_prior)]
