"""Class histograms of a simulated dataset, and the class floors of the demo world."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pc2d.sim.histogram import FILE, MIN_INSTANCE_POINTS, SequenceCounts, floor_violations, per_class, summarise


def test_counts_give_exact_points_shares_and_instances() -> None:
    c = SequenceCounts()
    # SemanticKITTI raw ids: 10 car (two instances, one too small to count), 252 moving-car (a third one),
    # 40 road, 0 unlabelled
    raw = np.array([10] * 30 + [10] * 5 + [252] * 25 + [40] * 40 + [0] * 10)
    inst = np.array([1] * 30 + [2] * 5 + [3] * 25 + [0] * 50)
    c.add(raw, inst)
    table = per_class(c, "semantickitti", "common10")
    # 5 points < MIN_INSTANCE_POINTS; 25 of the 60 car points are a moving car's
    assert table["car"] == {"points": 60, "share": 0.6, "instances": 2, "moving_share": 25 / 60}
    assert table["drivable-surface"]["points"] == 40 and table["drivable-surface"]["moving_share"] == 0.0
    assert table["bicycle"] == {"points": 0, "share": 0.0, "instances": 0, "moving_share": 0.0}
    assert MIN_INSTANCE_POINTS == 20
    again = SequenceCounts.from_json(json.loads(json.dumps(c.to_json())))
    assert again == c


def test_split_histograms_keep_instances_of_sequences_apart() -> None:
    a, b = SequenceCounts(), SequenceCounts()
    a.add(np.array([10] * 20), np.array([1] * 20))
    b.add(np.array([10] * 20), np.array([1] * 20))  # same instance id, another sequence: another car
    hist = summarise({"00": a, "01": b}, "semantickitti")
    train = hist["systems"]["common10"]["splits"]["train"]
    assert train["sequences"] == ["00", "01"] and train["classes"]["car"]["instances"] == 2
    problems = floor_violations(hist, "common10")
    assert "00 car: 1 instances" in problems and "00 bicycle: 0.000 % of the labelled points" in problems


# classes the world never writes: no floor can apply to them
NEVER_WRITTEN = {"sk19": {"other_ground"}, "ns16": {"other_flat", "trailer"}}


@pytest.mark.slow
def test_demo_target_world_meets_the_class_floors_in_every_sequence(tmp_path: Path) -> None:
    """Every common10 class, in every sequence of the demo target (train 00, 01, val 10, test 08): >= 0.2 % of
    the labelled points and, for things, >= 10 instances; so does every sk19 class the world writes but
    traffic signs and fences, which fall below 0.2 % in some sequences (parked vehicles hide the curb and the
    lot lines; the README says so)."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    root = simulate(load_sim_config("semantickitti", "demo", ["seed=0"]), tmp_path, progress=False)
    hist = json.loads((root / FILE).read_text())
    assert set(hist["systems"]["common10"]["sequences"]) == {"00", "01", "10", "08"}
    assert floor_violations(hist, "common10") == []
    assert floor_violations(hist, "sk19", skip=NEVER_WRITTEN["sk19"] | {"traffic_sign", "fence"}) == []
    shares = hist["systems"]["common10"]["splits"]["train"]["classes"]
    assert shares["drivable-surface"]["share"] > shares["car"]["share"] > shares["bicycle"]["share"]


@pytest.mark.slow
def test_demo_source_world_meets_the_class_floors_per_split(tmp_path: Path) -> None:
    """The nuScenes-format source (4-s scenes): every common10 class meets the floors over the training split
    (the one the demo learns from; the one-scene test split falls short on trucks and other vehicles), and every
    ns16 class the world writes is in it (its buses fall short of 10 instances); per scene every common10 class
    is present (the README lists the per-scene instance shortfalls)."""
    from pc2d.sim.config import load_sim_config
    from pc2d.sim.simulate import simulate

    root = simulate(load_sim_config("nuscenes", "demo", ["seed=0"]), tmp_path, progress=False)
    hist = json.loads((root / FILE).read_text())

    def train(problems: list[str]) -> list[str]:
        return [p for p in problems if p.startswith("train ")]

    assert train(floor_violations(hist, "common10", level="splits")) == []
    assert train(floor_violations(hist, "ns16", level="splits", min_share=1e-4, min_instances=1,
                                  skip=NEVER_WRITTEN["ns16"])) == []
    assert floor_violations(hist, "common10", min_share=1e-4, min_instances=1) == []
