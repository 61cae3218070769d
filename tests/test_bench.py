"""The `ffn bench` suite: its registry, one tiny run end to end, records, and refused input."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

import ffn
from ffn import bench
from ffn.bench.plan import in_registry_order
from ffn.cli import main
from ffn.control import DEFAULT_LAW, LAWS
from ffn.demo import DEMO_DURATION_S, PAPER_CASES, demo_push
from ffn.errors import ParameterError
from ffn.sim import PinocchioBackend

# The keys of a JSON row, in order, as src/ffn/bench.py wrote them before the split into a
# package (taken from a full `ffn bench --json` run of that code).
ROW_KEYS = [
    "robot",
    "law",
    "scenario",
    "measure",
    "cf",
    "cd",
    "cg",
    "estimates",
    "nrmse",
    "max_tip_error_mm",
    "drift_mm",
    "stable",
    "peak_force_n",
    "step_us_median",
    "step_us_p95",
    "realtime_factor",
    "realtime_factor_cpu",
    "joints",
    "force_frame",
    "duration_s",
    "peak_tip_displacement_mm",
    "ideal_peak_tip_displacement_mm",
    "ideal_within_limits",
    "residual_speed_mm_s",
    "ideal_residual_speed_mm_s",
    "came_to_rest",
    "replay_matches_run",
    "trip_time_s",
    "trip_reason",
    "cf_realised",  # issue 10: the cf the law realised
    "servo_profile",  # issue 11: the truth profile the arm ran (bench --servo-profile)
    "draw_seed",  # ... and the seed of its draw (--servo-profile random --draws N)
    "worst_joint",  # issue 11: which joint sets nrmse,
    "loaded_nrmse",  # ... the nrmse over the joints the push loads past their friction,
    "unloaded_joints",  # ... and the moving joints it does not
    "nrmse_at_cf_realised",  # ... and nrmse against eq. (6) at the cf the law realised
    "rest_hold",  # whether the law ran behind the cell's rest hold (bench --rest-hold)
]
# ... and of the document around them.
DOC_KEYS = [
    "suite",
    "laws",
    "default_law",
    "estimates",
    "rest_hold",
    "jobs",
    "wall_s",
    "cpu_count",
    "load_average_1min",
    "figures",
    "results",
]


def _strict(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _row(**values):
    """A Row with neutral values, for the reporting tests."""
    base = dict.fromkeys(ROW_KEYS)
    base |= {"robot": "mk3s", "law": "paper", "scenario": "tip-push", "measure": "fidelity"}
    base |= {"cf": 1.0, "cd": 0.0, "cg": 0.0, "estimates": "exact", "stable": True}
    base |= {"peak_force_n": 100.0, "joints": 2, "duration_s": 0.6, "trip_reason": ""}
    base |= {"peak_tip_displacement_mm": 1.0, "ideal_peak_tip_displacement_mm": 1.0}
    base |= {"ideal_within_limits": True, "replay_matches_run": True}
    return bench.Row(**(base | values))


@pytest.fixture(scope="module")
def mk3s_entry():
    return next(r for r in bench.suite_robots() if r.name == "mk3s")


def test_registry_holds_the_issue_robots_and_scenarios():
    names = [r.name for r in bench.suite_robots()]
    assert len(names) == len(set(names))
    assert {"mk3s", "kr6r900", "ur5", "ur10", "panda"} <= set(names)
    from_erd = {"xarm7", "z1", "talos_arm"} & set(names)
    assert len(from_erd) >= 2
    assert set(names) <= set(ffn.registry_names())
    scenarios = {s.name: s for s in bench.suite_scenarios()}
    assert {s.measure for s in scenarios.values()} == {"fidelity", "drift", "settle"}
    places = {"none" if s.force is None else s.force.where for s in scenarios.values()}
    assert places == {"tip", "middle", "none"}
    assert scenarios["tip-push"].coefficients == PAPER_CASES
    rest = next(s for s in scenarios.values() if s.measure == "drift")
    assert rest.duration_s >= 10.0 and rest.force is None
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
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.force.peak_n = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        _row().nrmse = 0.0


def test_default_push_record_is_the_demos_push(mk3s_entry):
    robot = ffn.load_robot("mk3s")
    built, demo = bench.PushSpec().build(robot, mk3s_entry), demo_push(robot)
    for name in ("peak_n", "start_s", "rise_s", "hold_s", "release_s", "frame"):
        assert getattr(built, name) == getattr(demo, name)
    np.testing.assert_array_equal(built.direction, demo.direction)
    middle = bench.PushSpec("middle", peak_n=20.0).build(robot, mk3s_entry)
    assert middle.frame == mk3s_entry.middle_frame and middle.peak_n == 20.0
    spec = bench.PushSpec(direction=[0, 1, 0])  # a list is kept as a tuple: hashable, frozen
    assert spec.direction == (0.0, 1.0, 0.0) and hash(spec) == hash(
        bench.PushSpec(direction=(0, 1, 0))
    )


@pytest.mark.parametrize("entry", bench.suite_robots(), ids=lambda r: r.name)
def test_middle_frame_is_a_middle_link_that_a_push_moves(entry):
    robot = ffn.load_robot(entry.name)
    robot.frame_id(entry.middle_frame)
    assert entry.middle_frame != robot.tip_frame
    plant = PinocchioBackend(robot)
    plant.reset(robot.home)
    # the suite's -x push, 1 N
    tau = plant.external_torque(np.array([-1.0, 0.0, 0.0]), entry.middle_frame)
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


def test_tiny_run_writes_the_json_schema_and_a_table(tmp_path, capsys, monkeypatch):
    for name in ("FORCE_COLOR", "TTY_COMPATIBLE"):  # rich would take stderr for a terminal
        monkeypatch.delenv(name, raising=False)
    out, table = tmp_path / "bench.json", tmp_path / "bench.md"
    args = ["bench", "--robots", "mk3s", "--scenarios", "tip-push", "--laws", "paper"]
    code = main([*args, "--jobs", "1", "--json", str(out), "--markdown", str(table)])
    assert code == 0
    doc = _strict(out.read_text())
    assert list(doc) == DOC_KEYS
    rows = doc["results"]
    assert len(rows) == len(PAPER_CASES)
    for row in rows:
        assert list(row) == ROW_KEYS  # the same keys, in the same order, as before the split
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
    assert doc["rest_hold"] is False and not any(r["rest_hold"] for r in rows)  # the law alone
    figures = doc["figures"]
    assert figures["robot"] == "kr6r900" and figures["realtime_factor"] > 0
    assert [s["law"] for s in figures["steps"]] == ["paper"]
    text = table.read_text()
    assert "| mk3s | paper | tip-push |" in text and "real time" in text
    captured = capsys.readouterr()
    assert "real time" in captured.out
    # stderr is not a terminal here: progress as plain lines, no carriage returns
    assert "\r" not in captured.err
    assert f"bench {len(PAPER_CASES)}/{len(PAPER_CASES)} (100 %)" in captured.err


def test_pool_gives_the_same_numbers_as_one_process():
    kw = {"robots": ["mk3s"], "scenarios": ["tip-push"], "laws": ["paper"], "figures": False}
    one = bench.run_suite(jobs=1, progress=False, **kw)
    two = bench.run_suite(jobs=2, progress=False, **kw)
    keys = ("cf", "cd", "cg", "nrmse", "max_tip_error_mm", "stable", "trip_time_s")
    assert [[getattr(r, k) for k in keys] for r in one.rows] == [
        [getattr(r, k) for k in keys] for r in two.rows
    ]
    assert (one.jobs, two.jobs) == (1, 2)


def test_rest_and_release_measures(mk3s_entry):
    rest = bench.Scenario("rest-short", None, 0.2, ((1.0, 0.5, 0.0),), "drift")
    row, trace = bench.run_one(bench.Task(mk3s_entry, "paper", rest, 1.0, 0.5, 0.0, True))
    assert list(row.as_dict()) == ROW_KEYS
    assert row.nrmse is None  # eq. (6) does not move: nothing to normalise by
    assert row.drift_mm is not None and row.drift_mm >= 0
    assert row.peak_force_n == 0.0 and row.came_to_rest is None and row.force_frame is None
    assert trace is not None and trace.t.shape == trace.tip_mm.shape and trace.trip is None
    release = bench.Scenario(
        "release-short", bench.PushSpec("tip"), 0.5, ((1.0, 0.5, 0.0),), "settle"
    )
    row, trace = bench.run_one(bench.Task(mk3s_entry, "paper", release, 1.0, 0.5, 0.0))
    assert trace is None  # not asked for
    assert row.stable and isinstance(row.came_to_rest, bool)
    assert row.came_to_rest == (row.residual_speed_mm_s < bench.REST_SPEED_MM_S)
    assert math.isfinite(row.ideal_residual_speed_mm_s)


def test_a_scenario_written_as_data_plans_and_runs(mk3s_entry):
    # A new scenario needs no code and no registry entry: a record with its force record.
    side = bench.Scenario(
        "side-push",
        bench.PushSpec("middle", peak_n=20.0, direction=(-2.0, 0.0, 0.0), hold_s=0.05),
        0.3,
        ((1.0, 0.5, 0.0),),
        "fidelity",
        description="a lighter, longer -x push on the middle link",
    )
    tasks = bench.plan(robots=["mk3s"], laws=["paper"], scenarios=[side, "tip-push"])
    assert [t.scenario.name for t in tasks].count("side-push") == 1
    assert len(tasks) == 1 + len(PAPER_CASES)
    kw = {"jobs": 1, "figures": False, "progress": False, "keep_traces": True}
    result = bench.run_suite(robots=[mk3s_entry], laws=["paper"], scenarios=[side], **kw)
    (row,) = result.rows
    assert row.scenario == "side-push" and row.force_frame == mk3s_entry.middle_frame
    assert row.stable and row.peak_force_n == pytest.approx(20.0)
    assert row.nrmse is not None and row.peak_tip_displacement_mm > 0
    assert set(result.traces) == {row.key}
    assert "| mk3s | paper | side-push | (1, 0.5, 0) |" in bench.to_markdown(result)


def test_local_executor_keeps_the_order_and_reports_each_result():
    seen = []
    assert bench.LocalExecutor(1).map(abs, [-3, 1, -2], seen.append) == [3, 1, 2]
    assert seen == [3, 1, 2]
    seen.clear()
    assert bench.LocalExecutor(2).map(abs, [-3, 1, -2, 5], seen.append) == [3, 1, 2, 5]
    assert sorted(seen) == [1, 2, 3, 5]
    assert isinstance(bench.LocalExecutor(2), bench.Executor)
    for bad in (0, 1.5, True):
        with pytest.raises(ParameterError, match="jobs must be a whole number >= 1"):
            bench.LocalExecutor(bad)


def test_run_suite_takes_jobs_or_an_executor_not_both():
    with pytest.raises(ParameterError, match="jobs or an executor, not both"):
        bench.run_suite(robots=["mk3s"], jobs=1, executor=bench.LocalExecutor(1), progress=False)


def test_rows_are_reported_in_registry_order_with_new_names_last():
    rows = [
        _row(scenario="side-push"),
        _row(scenario="rest", cf=0.5),
        _row(robot="kr6r900"),
        _row(law=DEFAULT_LAW),
        _row(),
    ]
    order = [(r.robot, r.law, r.scenario) for r in in_registry_order(rows)]
    assert order == [
        ("mk3s", "paper", "tip-push"),
        ("mk3s", "paper", "rest"),
        ("mk3s", "paper", "side-push"),
        ("mk3s", DEFAULT_LAW, "tip-push"),
        ("kr6r900", "paper", "tip-push"),
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "ur55"], "unknown robot 'ur55' for ffn bench; known: .*mk3s"),
        (["--laws", "nolaw"], "unknown law 'nolaw' for ffn bench; known: .*paper"),
        (["--scenarios", "jump"], "unknown scenario 'jump' for ffn bench; known: .*rest"),
        (["--jobs", "0"], "jobs must be a whole number >= 1, got 0"),
        (["--seed", "3"], "matched has no noise \\(got draws=None, seed=3\\)"),
        (["--servo-profile", "typical", "--draws", "0"], "draws must be a whole number >= 1"),
        (["--servo-profile", "harsh", "--seed", "-2"], "seed must be a whole number >= 0"),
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
        bench.Scenario("bad", bench.PushSpec(), 0.6, ((0.0, 0.0, 0.0),), "fidelity")
    with pytest.raises(ParameterError, match="push where must be 'tip' or 'middle', got 'elbow'"):
        bench.PushSpec("elbow")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="direction must be a non-zero 3-vector"):
        bench.PushSpec(direction=(0.0, 0.0, 0.0))
    with pytest.raises(ParameterError, match="rise_s must be > 0"):
        bench.PushSpec(rise_s=0.0)
    with pytest.raises(ParameterError, match="force must be a force record"):
        bench.Scenario("bad", "tip", 0.6, PAPER_CASES, "fidelity")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="drift scenario has no force"):
        bench.Scenario("bad", bench.PushSpec(), 0.6, PAPER_CASES, "drift")
    with pytest.raises(ParameterError, match="drift scenario has no force"):
        bench.Scenario("bad", None, 0.6, PAPER_CASES, "fidelity")
    with pytest.raises(ParameterError, match="duration_s must be > 0"):
        bench.Scenario("bad", None, 0.0, PAPER_CASES, "drift")
    with pytest.raises(ParameterError, match="measure must be"):
        bench.Scenario("bad", None, DEMO_DURATION_S, PAPER_CASES, "wobble")  # type: ignore[arg-type]


def test_default_laws_are_the_paper_and_the_default():
    laws = bench.default_laws()
    assert laws[0] == "paper" and DEFAULT_LAW in laws and set(laws) <= set(LAWS)


def test_row_json_is_its_attributes_in_order():
    row = _row(nrmse=0.25, trip_time_s=None)
    doc = row.as_dict()
    assert list(doc) == ROW_KEYS
    assert doc["nrmse"] == 0.25 and doc["trip_time_s"] is None
    assert row.key == ("mk3s", "paper", "tip-push", 1.0, 0.0, 0.0)
    result = bench.SuiteResult((row,), None, 0.0, 1, False, ("paper",))
    assert list(_strict(bench.to_json(result))) == DOC_KEYS


def test_compare_matches_rows_with_a_saved_run(tmp_path, capsys):
    old = {"robot": "mk3s", "law": "paper", "scenario": "tip-push", "cf": 1.0, "cd": 0.0}
    old |= {"cg": 0.0, "nrmse": 0.5, "stable": True, "step_us_median": 9.0}
    gone = old | {"scenario": "rest"}
    new = _row(nrmse=0.25, step_us_median=9.0)
    result = bench.SuiteResult((new,), None, 0.0, 1, False, ("paper",))
    text = bench.compare({"results": [old, gone]}, result)
    assert "| mk3s | paper | tip-push | (1, 0, 0) | 0.5 / 0.25 | yes / yes | 9.0 / 9.0 |" in text
    assert "| mk3s | paper | rest | (1.0, 0.0, 0.0) | only in baseline" in text
    with pytest.raises(ParameterError, match="baseline must be"):
        bench.compare({"rows": []}, result)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["bench", "--baseline", str(bad)]) == 2
    assert "cannot read the baseline" in capsys.readouterr().err


def test_summary_counts_runs_within_the_issues_bounds():
    rest = {"scenario": "rest", "measure": "drift"}
    rows = [
        _row(nrmse=0.01, loaded_nrmse=0.01),
        _row(nrmse=0.03, loaded_nrmse=0.06),
        _row(nrmse=None, stable=False),
        _row(drift_mm=0.2, **rest),
        _row(drift_mm=3.0, **rest),
    ]
    lines = bench.summary_lines(rows)
    assert lines[2] == "| paper | tip-push | 3 | 2/3 | 2/3 | 1/3 | trips | 1/3 | - | - | - |"
    assert lines[3] == "| paper | rest | 2 | 2/2 | - | - | - | - | 1/2 | 3 | - |"


def test_plots_one_png_per_robot_with_a_trip_marker(tmp_path):
    t = np.linspace(0.0, 0.1, 11)
    trace = bench.Trace(t, t.copy(), t.copy(), t.copy(), trip=(0.1, 0.1))
    key = _row(stable=False).key
    result = bench.SuiteResult((_row(stable=False),), None, 0.0, 1, False, ("paper",), {key: trace})
    (path,) = bench.plot_suite(result, tmp_path)
    assert path.name == "bench_mk3s.png" and path.stat().st_size > 0


def test_named_profiles_run_noise_seeds_when_asked():
    """typical and harsh: --draws / --seed give noise seeds; neither, the profile as it is."""
    kw = {"robots": ["mk3s"], "laws": [DEFAULT_LAW], "scenarios": ["tip-push"]}
    as_is = bench.plan(servo_profile="typical", **kw)
    assert {t.draw_seed for t in as_is} == {None}
    seeds = bench.plan(servo_profile="typical", draws=3, seed=2, **kw)
    assert len(seeds) == 3 * len(as_is)
    assert sorted({t.draw_seed for t in seeds}) == [2, 3, 4]
    assert {t.draw_seed for t in bench.plan(servo_profile="harsh", seed=5, **kw)} == {5}
    assert {t.draw_seed for t in bench.plan(servo_profile="random", **kw)} == {0}
    assert {t.draw_seed for t in bench.plan(**kw)} == {None}


def test_the_runs_of_one_commissioned_arm_go_to_one_worker_together():
    """Off matched a draw's runs share one commissioning: batched when there are enough arms."""
    from ffn.bench.runner import _batches

    kw = {"robots": ["mk3s", "kr6r900"], "laws": [DEFAULT_LAW], "scenarios": ["tip-push"]}
    tasks = bench.plan(servo_profile="random", draws=4, **kw)
    batches = _batches(tasks, jobs=2)
    assert len(batches) == 8  # 2 robots x 4 draws
    flat = [t for b in batches for t in b]
    assert len(flat) == len(tasks) and set(flat) == set(tasks)
    assert {len(b) for b in batches} == {len(PAPER_CASES)}
    for batch in batches:
        assert len({(t.robot.name, t.draw_seed) for t in batch}) == 1
    # fewer arms than two per worker: one run per batch, so that every worker has work
    assert _batches(tasks, jobs=5) == [(t,) for t in tasks]
    # matched runs share no commissioning: one run per batch
    matched = bench.plan(**kw)
    assert _batches(matched, jobs=1) == [(t,) for t in matched]


def test_a_noise_seed_changes_a_typical_run_and_seed_0_is_the_profile_as_it_is():
    """The bench's typical row is noise seed 0; another seed is another noise record."""
    from ffn.bench.runs import run_one

    kw = {"robots": ["mk3s"], "laws": [DEFAULT_LAW], "scenarios": ["tip-push"]}
    pick = [t for t in bench.plan(servo_profile="typical", **kw) if (t.cf, t.cd) == (1.0, 0.0)]
    (as_is,) = pick
    seed0, seed1 = (
        t for t in bench.plan(servo_profile="typical", draws=2, **kw) if (t.cf, t.cd) == (1.0, 0.0)
    )
    rows = [run_one(t)[0] for t in (as_is, seed0, seed1)]
    assert [r.draw_seed for r in rows] == [None, 0, 1]
    assert rows[0].nrmse == rows[1].nrmse
    assert rows[1].nrmse != rows[2].nrmse


def test_the_profile_table_gives_the_spread_and_the_cf_the_laws_realised():
    """Per case: stable share, nrmse percentiles (a trip counts as infinite) and cf_realised."""
    from ffn.bench.report import profile_lines

    kw = {"servo_profile": "random", "cf": 0.5}
    rows = [
        _row(draw_seed=0, nrmse=0.4, cf_realised=0.745, **kw),
        _row(draw_seed=1, nrmse=0.5, cf_realised=0.727, **kw),
        _row(draw_seed=2, nrmse=None, stable=False, cf_realised=0.7, **kw),
        _row(draw_seed=0, nrmse=0.1, cf_realised=1.0, servo_profile="random"),
    ]
    header, rule, light, heavy = profile_lines(rows)
    assert header.split("|")[-2].strip() == "cf_realised"
    assert rule.count("|") == header.count("|")
    assert light == (
        "| mk3s | paper | random | (0.5, 0, 0) | 3 | 67% | 0.5 | inf | inf | 0.7-0.745 |"
    )
    assert heavy.endswith("| 1 | 100% | 0.1 | 0.1 | 0.1 | 1 |")


def test_rest_hold_plans_on_the_suite_runs_and_not_on_the_safety_group():
    kw = {"robots": ["mk3s"], "laws": [DEFAULT_LAW]}
    held = bench.plan(scenarios=["tip-push", "rest"], rest_hold=True, **kw)
    assert held and all(t.rest_hold for t in held)
    assert not any(t.rest_hold for t in bench.plan(scenarios=["rest"], **kw))
    safety = bench.plan(scenarios=["safety"], rest_hold=True, **kw)  # their own composition
    assert safety and not any(t.rest_hold for t in safety)
    with pytest.raises(ParameterError, match="rest_hold must be True or False, got 'yes'"):
        bench.plan(rest_hold="yes", **kw)


def test_behind_the_rest_hold_a_typical_kr6_stays_put_where_the_law_alone_drifts():
    """docs/bench.md, "The law behind the rest hold": (1, 0, 0) at rest on typical.

    The law alone drifts there (eq. (6) is a frictionless arm; the monitor's noise and bias
    move it past stiction: in 10 s its A6 reaches the joint range); behind the rest hold
    nothing moves. Both runs are the bench's, 3 s of the rest scenario.
    """
    entry = next(r for r in bench.suite_robots() if r.name == "kr6r900")
    rest = bench.Scenario("rest-3s", None, 3.0, ((1.0, 0.0, 0.0),), "drift")
    runs = {
        hold: bench.run_one(
            bench.Task(entry, DEFAULT_LAW, rest, 1.0, 0.0, 0.0, servo_profile="typical",
                       rest_hold=hold)
        )[0]
        for hold in (False, True)
    }  # fmt: skip
    assert runs[True].rest_hold and not runs[False].rest_hold
    assert runs[True].stable and runs[True].drift_mm < 1e-3
    assert runs[False].drift_mm > 0.1  # the reason for the option: the law alone moves


def test_rest_hold_on_matched_runs_the_law_behind_it(mk3s_entry):
    rest = bench.Scenario("rest-short", None, 0.2, ((1.0, 0.0, 0.0),), "drift")
    row, _ = bench.run_one(bench.Task(mk3s_entry, DEFAULT_LAW, rest, 1.0, 0.0, 0.0, rest_hold=True))
    assert row.rest_hold and row.stable and row.drift_mm == 0.0


def test_the_cli_hands_rest_hold_to_the_suite(monkeypatch, capsys):
    seen = {}

    def fake_run_suite(**kwargs):
        seen.update(kwargs)
        raise ParameterError("stop here")  # the CLI's own error path: exit 2, one line

    monkeypatch.setattr(bench, "run_suite", fake_run_suite)
    assert main(["bench", "--robots", "mk3s", "--rest-hold"]) == 2
    assert seen["rest_hold"] is True
    assert main(["bench", "--robots", "mk3s"]) == 2 and seen["rest_hold"] is False
    assert "stop here" in capsys.readouterr().err
