"""The object vote of the fusion (fusion.objects): components of occupied cells, one thing class per object."""

from __future__ import annotations

import numpy as np
import torch

from pc2d.fusion.objects import object_vote, voxel_components
from pc2d.fusion.voting import Accumulator, finalize
from pc2d.taxonomy import get_system


def test_thing_ids_are_the_countable_classes_of_each_system() -> None:
    assert get_system("common10").thing_ids == [1, 2, 3, 4, 5, 6]
    sk19 = get_system("sk19")
    assert [sk19.classes[i] for i in sk19.thing_ids] == ["car", "bicycle", "motorcycle", "truck", "other_vehicle",
                                                         "pedestrian", "bicyclist", "motorcyclist"]


def test_cells_that_touch_by_a_corner_are_one_component_and_a_gap_of_one_cell_splits() -> None:
    points = np.array([[0.1, 0.1, 0.1], [0.2, 0.3, 0.1],  # one cell
                       [1.1, 1.2, 1.3],  # the diagonal neighbour cell (1, 1, 1)
                       [3.5, 1.1, 1.1],  # cell (3, 1, 1): one empty cell (2, 1, 1) away
                       [-0.5, 0.2, 0.2]])  # cell (-1, 0, 0): a face neighbour of the first
    comp = voxel_components(points, 1.0)
    assert comp[0] == comp[1] == comp[2] == comp[4]
    assert comp[3] != comp[0]
    assert sorted(set(comp.tolist())) == [0, 1]
    assert voxel_components(np.zeros((0, 3)), 1.0).tolist() == []


def test_every_point_of_an_object_takes_its_most_scored_thing_class_and_keeps_its_values() -> None:
    # classes: 0 background, 1 car, 2 truck, 3 road (things: 1, 2); points 0-2 one object, 3 far away, 4 road
    probs = torch.tensor([[0.0, 0.6, 0.3, 0.1],  # car
                          [0.0, 0.2, 0.5, 0.3],  # truck
                          [0.0, 0.5, 0.4, 0.1],  # car: the object sums car 1.3, truck 1.2
                          [0.0, 0.1, 0.7, 0.2],  # truck, alone
                          [0.1, 0.1, 0.0, 0.8]])  # road, inside the object's cells: not a thing, kept
    points = np.array([[0.0, 0, 0], [0.2, 0, 0], [0.4, 0, 0], [5.0, 0, 0], [0.2, 0.1, 0]])
    out = object_vote(points, probs, [1, 2], 0.25)
    assert out.argmax(1).tolist() == [1, 1, 1, 2, 3]
    assert torch.equal(out[1], torch.tensor([0.0, 0.5, 0.2, 0.3]))  # its top thing score moved to car
    assert torch.equal(out[[0, 2, 3, 4]], probs[[0, 2, 3, 4]])
    assert torch.allclose(out.sum(1), probs.sum(1))


def test_finalize_votes_objects_only_when_asked_and_leaves_unseen_points_unlabelled() -> None:
    acc = Accumulator(3, 4, "cpu")
    acc.scores = torch.tensor([[0.0, 2.0, 1.0, 0.0], [0.0, 1.0, 3.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    acc.seen = torch.tensor([1, 1, 0], dtype=torch.int32)
    points = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], np.float32)
    assert finalize(acc, points).label.tolist() == [1, 2, 0]
    voted = finalize(acc, points, object_voxel=0.5, thing_ids=[1, 2])
    assert voted.label.tolist() == [2, 2, 0]  # truck 2/3 + 3/4 against car 2/3 + 1/4
    assert np.allclose(voted.confidence, [2 / 3, 3 / 4, 0])
