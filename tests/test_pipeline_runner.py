"""The stage runner: finished stages are skipped, ``jobs=2`` runs stages whose needs have finished side by side in
their own processes (logs, markers, results as a sequential run), a failing stage is raised after the others
finished, and the run's wall time counts overlapping stages once (pipeline.runner, pipeline.parallel)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from pc2d.errors import ConfigError, DataError
from pc2d.pipeline.parallel import _admit, last_line, needs_of, run_side_by_side
from pc2d.pipeline.runner import Context, Stage, busy_seconds, marker, run_stages


# stage functions at module level: a stage run in its own process is sent there by reference
def first(ctx: Context) -> dict:
    print("first writes its value")
    return {"value": 3}


def slow_double(ctx: Context) -> dict:
    time.sleep(2.0)
    return {"value": 2 * ctx.results["first"]["value"]}


def slow_square(ctx: Context) -> dict:
    time.sleep(2.0)
    return {"value": ctx.results["first"]["value"] ** 2}


def total(ctx: Context) -> dict:
    return {"value": sum(ctx.results[k]["value"] for k in ("first", "double", "square"))}


def start_method(ctx: Context) -> dict:
    import multiprocessing

    return {"start_method": multiprocessing.get_start_method()}


def broken(ctx: Context) -> dict:
    raise DataError(ctx.out / "scan.bin", "size is not a multiple of 16 bytes")


def chain(middle=slow_square) -> list[Stage]:  # noqa: ANN001
    return [Stage("first", first, needs=()), Stage("double", slow_double, needs=("first",), cores=1),
            Stage("square", middle, needs=("first",), cores=1), Stage("total", total)]


def test_busy_seconds_counts_overlapping_intervals_once() -> None:
    assert busy_seconds([]) == 0.0
    assert busy_seconds([(0.0, 2.0), (1.0, 3.0), (5.0, 6.0)]) == 4.0
    assert busy_seconds([(2.0, 3.0), (0.0, 10.0)]) == 10.0
    assert busy_seconds([(0.0, 1.0), (1.0, 2.0)]) == 2.0


def test_needs_default_to_every_earlier_stage_and_must_come_earlier() -> None:
    stages = chain()
    assert needs_of(stages[3], stages) == ["first", "double", "square"]
    assert needs_of(stages[1], stages) == ["first"]
    assert needs_of(stages[1], stages[1:]) == []  # a need outside the run (finished or not asked for) is ignored
    with pytest.raises(ConfigError, match="double needs"):
        needs_of(stages[1], [stages[1], stages[0]])


def test_whole_machine_stages_run_beside_one_core_stages_at_low_priority_only() -> None:
    heavy, light, light2 = Stage("heavy", first), Stage("light", first, cores=1), Stage("light2", first, cores=1)
    names = lambda admitted: [(s.name, low) for s, low in admitted]  # noqa: E731
    assert names(_admit([light, heavy], [], 2)) == [("heavy", False), ("light", True)]  # heavy first
    assert names(_admit([light, light2], [], 2)) == [("light", False), ("light2", False)]
    assert names(_admit([heavy], [(light, False)], 2)) == []  # waits for the normal-priority one-core stage
    assert names(_admit([heavy], [(light, True)], 2)) == [("heavy", False)]
    assert names(_admit([light2], [(heavy, False)], 2)) == [("light2", True)]
    assert names(_admit([light, light2], [(heavy, False)], 2)) == [("light", True)]  # at most jobs at once
    assert names(_admit([heavy, light], [], 1)) == [("heavy", False)]


def test_two_jobs_run_independent_stages_side_by_side_and_match_a_sequential_run(tmp_path: Path) -> None:
    seq = run_stages(chain(), Context(cfg=None, out=tmp_path / "seq"))
    par = run_side_by_side(chain(), Context(cfg=None, out=tmp_path / "par"), jobs=2)
    assert par.results == seq.results and par.results["total"] == {"value": 3 + 6 + 9}
    (a0, a1), (b0, b1) = par.intervals["double"], par.intervals["square"]
    assert a0 < b1 and b0 < a1  # the two 2-second stages overlapped
    assert par.intervals["total"][0] >= max(a1, b1)  # and the last stage waited for both
    assert busy_seconds(list(par.intervals.values())) < sum(par.timings.values())
    assert "first writes its value" in (tmp_path / "par" / "first" / "log.txt").read_text()
    record = json.loads(marker(tmp_path / "par", "square").read_text())
    assert record["result"] == {"value": 9} and record["started"] < record["finished"]
    again = run_side_by_side(chain(), Context(cfg=None, out=tmp_path / "par"), jobs=2)  # resumes: nothing runs
    assert again.intervals == par.intervals


def test_a_stage_in_its_own_process_starts_its_workers_as_the_platform_does(tmp_path: Path) -> None:
    """Not spawned like the stage itself: DataLoader workers of a sequential run are forked on Linux."""
    import multiprocessing

    stages = [Stage("one", start_method, needs=(), cores=1), Stage("two", start_method, needs=(), cores=1)]
    ctx = run_side_by_side(stages, Context(cfg=None, out=tmp_path), jobs=2)
    assert ctx.results["one"] == ctx.results["two"] == {"start_method": multiprocessing.get_start_method()}


def test_a_failing_stage_lets_the_others_finish_then_raises_its_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="scan.bin: size is not a multiple of 16 bytes") as err:
        run_side_by_side(chain(middle=broken), Context(cfg=None, out=tmp_path), jobs=2)
    assert err.value.path == tmp_path.resolve() / "scan.bin"
    assert json.loads(marker(tmp_path, "double").read_text())["result"] == {"value": 6}  # kept for the re-run
    assert not marker(tmp_path, "square").exists() and not marker(tmp_path, "total").exists()
    assert "DataError" not in last_line(tmp_path / "double" / "log.txt")
    log = (tmp_path / "square" / "log.txt").read_text()  # the failing stage's log ends with its traceback
    assert "Traceback" in log and log.rstrip().endswith("size is not a multiple of 16 bytes")


def test_last_line_is_a_progress_bars_latest_state(tmp_path: Path) -> None:
    log = tmp_path / "log.txt"
    log.write_text("start\ntrain:  10%|#  | 1/10\rtrain:  20%|## | 2/10\r")
    assert last_line(log) == "train:  20%|## | 2/10"
    assert last_line(tmp_path / "missing.txt") == ""


def test_the_runs_wall_time_counts_stages_without_start_and_end_one_after_another(tmp_path: Path) -> None:
    from pc2d.report.experiment import run_wall_seconds

    ctx = Context(cfg=None, out=tmp_path, timings={"a": 5.0, "b": 4.0, "old": 3.0},
                  intervals={"a": (100.0, 105.0), "b": (101.0, 105.0)})
    assert run_wall_seconds(ctx) == 5.0 + 3.0
    marker(tmp_path, "old").parent.mkdir(parents=True)
    marker(tmp_path, "old").write_text(json.dumps({"stage": "old", "seconds": 3.0, "result": {}}))  # an older pc2d
    again = run_stages([Stage("old", first)], Context(cfg=None, out=tmp_path))
    assert again.timings == {"old": 3.0} and again.intervals == {}


def test_each_model_is_scored_once_trained_and_no_training_waits_for_a_score() -> None:
    """The experiment's graph: a model's scoring stage waits for that model alone (so it runs beside the other
    trainings), the gathering ``evaluate`` waits for every score, and no training or labelling stage waits for a
    scoring stage (none can read the test predictions)."""
    from pc2d.pipeline.experiment import MODEL_METHODS, STAGES, score_name

    needs = {s.name: needs_of(s, STAGES) for s in STAGES}
    scoring = {score_name(m) for m in MODEL_METHODS}
    assert {n: needs[n] for n in scoring} == {score_name(m): [m] for m in MODEL_METHODS}
    assert scoring <= set(needs["evaluate"])
    assert not any(scoring & set(needs[n]) for n in needs if n not in scoring | {"evaluate", "report"})
