"""Metric values on toy arrays computed by hand, under both ignore rules."""

import numpy as np
import pytest

from pc2d.metrics import ConfusionMatrix, format_table

# K = 4: 0 ignore, classes 1..3. Class 3 is absent from gt and only predicted on an ignored point.
GT = np.array([0, 1, 1, 1, 2, 2, 2, 1, 0])
PRED = np.array([1, 1, 1, 0, 2, 1, 0, 2, 3])


def _cm() -> ConfusionMatrix:
    cm = ConfusionMatrix(4)
    cm.update(GT, PRED)
    return cm


def test_matrix_drops_ignored_ground_truth() -> None:
    assert _cm().matrix.tolist() == [[0, 0, 0, 0], [1, 2, 1, 0], [1, 1, 1, 0], [0, 0, 0, 0]]


def test_semantickitti_rule_counts_ignore_predictions_as_misses() -> None:
    s = _cm().scores("semantickitti")
    # class 1: tp 2, gt row 4, pred column 3 -> 2 / 5; class 2: tp 1, row 3, column 2 -> 1 / 4
    assert np.isnan(s["iou"][0]) and np.isnan(s["iou"][3])
    assert s["iou"][1:3].tolist() == pytest.approx([0.4, 0.25])
    assert s["miou"] == pytest.approx(0.325)
    assert s["acc"] == pytest.approx(3 / 7)
    assert s["num_points"] == 7


def test_nuscenes_rule_does_not_count_ignore_predictions() -> None:
    s = _cm().scores("nuscenes", class_names=["ignore", "a", "b", "c"])
    # the ignore column is zeroed: class 1: tp 2, row 3, column 3 -> 2 / 4; class 2: tp 1, row 2, column 2 -> 1 / 3
    assert s["iou"][1:3].tolist() == pytest.approx([0.5, 1 / 3])
    assert s["miou"] == pytest.approx(5 / 12)
    assert s["acc"] == pytest.approx(3 / 5)
    assert s["per_class"]["a"] == pytest.approx(0.5) and np.isnan(s["per_class"]["c"])


def test_class_absent_from_gt_but_predicted_scores_zero() -> None:
    cm = ConfusionMatrix(3)
    cm.update(np.array([1, 1, 1, 1]), np.array([1, 1, 1, 2]))
    s = cm.scores()
    assert s["iou"][1:].tolist() == pytest.approx([0.75, 0.0])
    assert s["miou"] == pytest.approx(0.375)


def test_global_matrix_not_mean_of_scenes() -> None:
    a, b = ConfusionMatrix(3), ConfusionMatrix(3)
    a.update(np.array([1, 1, 2]), np.array([1, 1, 2]))  # per-scene mIoU 1.0
    b.update(np.array([1, 2, 2, 2]), np.array([2, 2, 2, 2]))  # per-scene mIoU (0 + 0.75) / 2
    a.merge(b)
    # global: class 1 tp 2, row 3, column 2 -> 2/3; class 2 tp 4, row 4, column 5 -> 4/5
    assert a.scores()["miou"] == pytest.approx((2 / 3 + 4 / 5) / 2)


def test_bad_inputs() -> None:
    cm = ConfusionMatrix(3)
    with pytest.raises(ValueError, match="2 ground-truth labels but 1 predictions"):
        cm.update(np.array([1, 2]), np.array([1]))
    with pytest.raises(ValueError, match="prediction ids must lie in 0..2"):
        cm.update(np.array([1]), np.array([3]))
    with pytest.raises(ValueError, match="unknown rule"):
        cm.scores("kitti")
    with pytest.raises(ValueError, match="cannot merge"):
        cm.merge(ConfusionMatrix(4))


def test_empty_matrix_scores_nan() -> None:
    s = ConfusionMatrix(3).scores()
    assert np.isnan(s["miou"]) and np.isnan(s["acc"])


def test_format_table() -> None:
    text = format_table(_cm().scores(), ["ignore", "car", "road", "sign"])
    rows = [line.split() for line in text.splitlines()]
    assert rows[2:5] == [["car", "40.0"], ["road", "25.0"], ["sign", "n/a"]]
    assert rows[6:8] == [["mIoU", "32.5"], ["accuracy", "42.9"]]
    assert "ignore" not in text.split("(")[0]
