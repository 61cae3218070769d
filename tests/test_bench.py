"""The `ffn bench` suite: its registry, one tiny run end to end, and refused input."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

import ffn
from ffn import bench
from ffn.cli import main
from ffn.control.forcefree import DEFAULT_LAW, LAWS
from ffn.demo import PAPER_CASES
from ffn.errors import ParameterError
from ffn.sim import Plant

SCHEMA = {
    "robot",
    "law",
    "scenario",
    "cf",
    "cd",
    "cg",
    "nrmse",
    "max_tip_error_mm",
    "drift_mm",
    "stable",
    "step_us_median",
    "step_us_p95",
    "realtime_factor",
}


def _strict(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_registry_holds_the_issue_robots_and_scenarios():
    names = [r.name for r in bench.suite_robots()]
    assert len(names) == len(set(names))
    assert {"mk3s", "kr6r900", "ur5", "ur10", "panda"} <= set(names)
    from_erd = {"xarm7", "z1", "talos_arm"} & set(names)
    assert len(from_erd) >= 2
    assert set(names) <= set(ffn.registry_names())
    scenarios = {s.name: s for s in bench.suite_scenarios()}
    assert {s.measure for s in scenarios.values()} == {"fidelity", "drift", "settle"}
    assert {s.where for s in scenarios.values()} == {"tip", "middle", "none"}
    assert scenarios["tip-push"].coefficients == PAPER_CASES
    rest = next(s for s in scenarios.values() if s.measure == "drift")
    assert rest.duration_s >= 10.0
    for s in scenarios.values():
        if s.measure == "settle":
            assert all(cd > 0 for _, cd, _ in s.coefficients)


def test_records_are_frozen():
    robot = bench.suite_robots()[0]
    scenario = bench.suite_scenarios()[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.name = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.duration_s = 1.0


@pytest.mark.parametrize("entry", bench.suite_robots(), ids=lambda r: r.name)
def test_middle_frame_is_a_middle_link_that_a_push_moves(entry):
    robot = ffn.load_robot(entry.name)
    fid = robot.frame_id(entry.middle_frame)
    assert entry.middle_frame != robot.tip_frame
    plant = Plant(robot)
    plant.reset(robot.home)
    tau = plant.external_torque(np.array([-1.0, 0.0, 0.0]), fid)  # the suite's -x push, 1 N
    # Some joint feels it through a lever of 5 cm at least (chosen: a push the arm yields to,
    # not one that passes through the joint axes).
    assert np.abs(tau).max() > 0.05
    assert np.abs(tau[-1]) < 1e-9  # ... but not the last one: the frame is before the wrist
    assert np.linalg.norm(robot.frame_position(robot.home, entry.middle_frame)) > 0


def test_quick_plan_is_the_papers_three_cases_on_mk3s_and_the_six_axis_arm():
    tasks = bench.plan(quick=True)
    assert {t.robot.name for t in tasks} == {"mk3s", "kr6r900"}
    assert {t.scenario.name for t in tasks} == {"tip-push"}
    assert {t.law for t in tasks} == {"paper", DEFAULT_LAW}
    for law in {"paper", DEFAULT_LAW}:
        for name in ("mk3s", "kr6r900"):
            cases = {(t.cf, t.cd, t.cg) for t in tasks if t.law == law and t.robot.name == name}
            assert cases == set(PAPER_CASES)
    assert any(r.six_axis and r.quick for r in bench.suite_robots())


def test_tiny_run_writes_the_json_schema_and_a_table(tmp_path, capsys):
    out, table = tmp_path / "bench.json", tmp_path / "bench.md"
    args = ["bench", "--robots", "mk3s", "--scenarios", "tip-push", "--laws", "paper"]
    code = main([*args, "--jobs", "1", "--json", str(out), "--markdown", str(table)])
    assert code == 0
    doc = _strict(out.read_text())
    rows = doc["results"]
    assert len(rows) == len(PAPER_CASES)
    for row in rows:
        assert SCHEMA <= set(row)
        assert row["robot"] == "mk3s" and row["law"] == "paper" and row["scenario"] == "tip-push"
        assert isinstance(row["stable"], bool)
        peak = ffn.load_robot("mk3s").demo_push_n
        if row["stable"]:  # a tripped run stops before the push is over
            assert row["peak_force_n"] == pytest.approx(peak)
        assert 0 < row["peak_force_n"] <= peak
        assert row["step_us_median"] > 0 and row["step_us_p95"] >= row["step_us_median"]
        assert row["realtime_factor"] > 0
        assert row["drift_mm"] is None  # drift is the rest scenario's measure
        if row["stable"]:
            assert row["nrmse"] >= 0 and row["max_tip_error_mm"] >= 0
        else:  # a tripped run did not follow eq. (6): no finite fidelity, and a reason
            assert row["nrmse"] is None and row["trip_reason"]
        assert row["replay_matches_run"]  # the timed replay saw what the run saw
    assert {(r["cf"], r["cd"], r["cg"]) for r in rows} == set(PAPER_CASES)
    figures = doc["figures"]
    assert figures["robot"] == "kr6r900" and figures["realtime_factor"] > 0
    assert [s["law"] for s in figures["steps"]] == ["paper"]
    text = table.read_text()
    assert "| mk3s | paper | tip-push |" in text and "real time" in text
    assert "real time" in capsys.readouterr().out


def test_pool_gives_the_same_numbers_as_one_process():
    kw = {"robots": ["mk3s"], "scenarios": ["tip-push"], "laws": ["paper"], "figures": False}
    one = bench.run_suite(jobs=1, progress=False, **kw)
    two = bench.run_suite(jobs=2, progress=False, **kw)
    keys = ("cf", "cd", "cg", "nrmse", "max_tip_error_mm", "stable", "trip_time_s")
    assert [[r[k] for k in keys] for r in one.rows] == [[r[k] for k in keys] for r in two.rows]


def test_rest_and_release_measures():
    mk3s = next(r for r in bench.suite_robots() if r.name == "mk3s")
    rest = bench.Scenario("rest-short", "none", 0.2, ((1.0, 0.5, 0.0),), "drift")
    row, traces = bench.run_one(bench.Task(mk3s, "paper", rest, 1.0, 0.5, 0.0, True))
    assert row["nrmse"] is None  # eq. (6) does not move: nothing to normalise by
    assert row["drift_mm"] is not None and row["drift_mm"] >= 0
    assert row["peak_force_n"] == 0.0 and row["came_to_rest"] is None
    assert traces is not None and traces["t"].shape == traces["tip_mm"].shape
    release = bench.Scenario("release-short", "tip", 0.5, ((1.0, 0.5, 0.0),), "settle")
    row, _ = bench.run_one(bench.Task(mk3s, "paper", release, 1.0, 0.5, 0.0))
    assert row["stable"] and isinstance(row["came_to_rest"], bool)
    assert row["came_to_rest"] == (row["residual_speed_mm_s"] < bench.REST_SPEED_MM_S)
    assert math.isfinite(row["ideal_residual_speed_mm_s"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "ur55"], "unknown robot 'ur55' for ffn bench; known: .*mk3s"),
        (["--laws", "nolaw"], "unknown law 'nolaw' for ffn bench; known: .*paper"),
        (["--scenarios", "jump"], "unknown scenario 'jump' for ffn bench; known: .*rest"),
        (["--jobs", "0"], "jobs must be a whole number >= 1, got 0"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(argv, message, capsys):
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ffn: error: ")
    assert re.search(message, err)


def test_unknown_estimates_are_refused():
    with pytest.raises(
        ParameterError, match="unknown estimates 'guessed'; known: exact, identified"
    ):
        bench.run_suite(robots=["mk3s"], estimates="guessed", progress=False)


def test_bad_scenario_record_is_refused():
    with pytest.raises(ParameterError, match="cf must be > 0"):
        bench.Scenario("bad", "tip", 0.6, ((0.0, 0.0, 0.0),), "fidelity")
    with pytest.raises(ParameterError, match="where must be"):
        bench.Scenario("bad", "elbow", 0.6, PAPER_CASES, "fidelity")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="drift scenario has no force"):
        bench.Scenario("bad", "tip", 0.6, PAPER_CASES, "drift")
    with pytest.raises(ParameterError, match="duration_s must be > 0"):
        bench.Scenario("bad", "none", 0.0, PAPER_CASES, "drift")


def test_default_laws_are_the_paper_and_the_default():
    laws = bench.default_laws()
    assert laws[0] == "paper" and DEFAULT_LAW in laws and set(laws) <= set(LAWS)


def test_compare_matches_rows_with_a_saved_run(tmp_path, capsys):
    row = {"robot": "mk3s", "law": "paper", "scenario": "tip-push", "cf": 1.0, "cd": 0.0}
    row |= {"cg": 0.0, "nrmse": 0.5, "stable": True, "step_us_median": 9.0}
    gone = row | {"scenario": "rest"}
    new = row | {"nrmse": 0.25}
    result = bench.SuiteResult([new], None, 0.0, 1, False, ("paper",))
    text = bench.compare({"results": [row, gone]}, result)
    assert "| mk3s | paper | tip-push | (1, 0, 0) | 0.5 / 0.25 | yes / yes | 9.0 / 9.0 |" in text
    assert "| mk3s | paper | rest | (1.0, 0.0, 0.0) | only in baseline" in text
    with pytest.raises(ParameterError, match="baseline must be"):
        bench.compare({"rows": []}, result)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["bench", "--baseline", str(bad)]) == 2
    assert "cannot read the baseline" in capsys.readouterr().err


def test_summary_counts_runs_within_the_issues_bounds():
    base = {"law": "paper", "cf": 1.0, "cd": 0.0, "cg": 0.0, "came_to_rest": None}
    push = base | {"scenario": "tip-push", "measure": "fidelity", "drift_mm": None}
    rest = base | {"scenario": "rest", "measure": "drift", "nrmse": None}
    rows = [
        push | {"nrmse": 0.01, "stable": True},
        push | {"nrmse": 0.03, "stable": True},
        push | {"nrmse": None, "stable": False},
        rest | {"drift_mm": 0.2, "stable": True},
        rest | {"drift_mm": 3.0, "stable": True},
    ]
    lines = bench.summary_lines(rows)
    assert lines[2] == "| paper | tip-push | 3 | 2/3 | 2/3 | 1/3 | trips | - | - | - |"
    assert lines[3] == "| paper | rest | 2 | 2/2 | - | - | - | 1/2 | 3 | - |"
