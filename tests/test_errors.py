"""Bad input as a new user gives it: one clear line, no traceback, no poisoned state (issue 10).

Every case is an ``FfnError`` (library) or exit 2 (CLI) with a one-line message naming the
value; the CLI cases also fail before any work (nothing on stdout, no file written).
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import ffn
from ffn.cli import main
from ffn.control import CommandLimits, from_identification, make_law
from ffn.control.faithful import MODEL_FREE_MIN_CF
from ffn.errors import (
    ConfigurationError,
    FfnError,
    FfnWarning,
    FileError,
    MonitorFaultError,
    ParameterError,
    RobotNotFoundError,
)
from ffn.files import check_output
from ffn.ident import load_estimates, save_model
from ffn.records import Trajectory
from ffn.runtime import TripRules, run
from ffn.sim import Push, SimulatedArm, run_forcefree, run_ideal, true_estimates
from ffn.timing import Timing
from ffn.viz.scene import ReplayRun
from ffn.viz.store import load_runs, save_runs

JUNK_URDF = "<robot name='junk'><link name='a'/></robot>"


@pytest.fixture(scope="module")
def est(mk3s):
    return true_estimates(mk3s)


def _push(**change):
    args = {
        "peak_n": 10.0,
        "direction": (1, 0, 0),
        "start_s": 0.0,
        "rise_s": 0.01,
        "hold_s": 0.0,
        "release_s": 0.01,
    }
    return Push.create(**(args | change))


def _ff(robot, **change):
    args = {"cf": 1.0, "cd": 0.0, "cg": 0.0, "duration_s": 0.005, "law": "paper"}
    return run_forcefree(robot, **(args | change))


def _ideal(robot, **change):
    return run_ideal(robot, **({"cf": 1.0, "cd": 0.0, "cg": 0.0, "duration_s": 0.005} | change))


def _law(robot, est, name="faithful", **kw):
    return make_law(name, robot.servo, est, cf=1.0, cd=0.0, cg=0.0, **kw)


def _rest(robot):
    return np.array(robot.home), np.zeros(robot.nq), np.zeros(robot.nq)


# (label, call(mk3s, est, tmp_path), error type, words of the message)
LIBRARY = [
    ("robot None", lambda r, e, p: ffn.load_robot(None), RobotNotFoundError, "got None"),
    ("robot 3", lambda r, e, p: ffn.load_robot(3), RobotNotFoundError, "got 3"),
    ("robot b''", lambda r, e, p: ffn.load_robot(b"mk3s"), RobotNotFoundError, "got b'mk3s'"),
    (
        "robot name 5000 long",
        lambda r, e, p: ffn.load_robot("a" * 5000),
        RobotNotFoundError,
        "unknown robot 'aaa",
    ),
    (
        "robot ur55",
        lambda r, e, p: ffn.load_robot("ur55"),
        RobotNotFoundError,
        "unknown robot 'ur55'; registry: kr6r900",
    ),
    (
        "urdf missing",
        lambda r, e, p: ffn.load_robot(p / "no.urdf"),
        RobotNotFoundError,
        "URDF file not found",
    ),
    (
        "urdf no joints",
        lambda r, e, p: ffn.load_robot(_file(p / "j.urdf", JUNK_URDF)),
        ConfigurationError,
        "nq=0",
    ),
    ("ideal cf 0", lambda r, e, p: _ideal(r, cf=0.0), ParameterError, "cf must be > 0, got 0.0"),
    (
        "ideal cd nan",
        lambda r, e, p: _ideal(r, cd=math.nan),
        ParameterError,
        "cd must be finite, got nan",
    ),
    (
        "ideal cg 'x'",
        lambda r, e, p: _ideal(r, cg="x"),
        ParameterError,
        "cg must be a number, got 'x'",
    ),
    (
        "ideal robot str",
        lambda r, e, p: run_ideal("mk3s", cf=1, cd=0, cg=0, duration_s=1),
        ParameterError,
        "robot must be a ffn.Robot",
    ),
    (
        "ideal timing float",
        lambda r, e, p: _ideal(r, timing=1e-3),
        ParameterError,
        "timing must be a ffn.Timing, got 0.001",
    ),
    (
        "ideal force str",
        lambda r, e, p: _ideal(r, force="push"),
        ParameterError,
        "force must be a force source",
    ),
    (
        "ideal duration 1e15 s",
        lambda r, e, p: _ideal(r, duration_s=1e15),
        ParameterError,
        "too long to record",
    ),
    (
        "ideal duration -1",
        lambda r, e, p: _ideal(r, duration_s=-1),
        ParameterError,
        "duration_s must be > 0, got -1",
    ),
    (
        "timing fraction",
        lambda r, e, p: Timing(1e-3, 3e-4),
        ParameterError,
        "whole multiple of the servo period 0.0003",
    ),
    (
        "timing 0",
        lambda r, e, p: Timing(0.0),
        ParameterError,
        "controller_period_s must be > 0, got 0.0",
    ),
    (
        "timing sampling",
        lambda r, e, p: Timing(monitor_sampling="median"),
        ParameterError,
        "unknown monitor_sampling 'median'",
    ),
    ("seed -1", lambda r, e, p: _ff(r, seed=-1), ParameterError, "seed must be in 0.."),
    (
        "seed 1.5",
        lambda r, e, p: _ff(r, seed=1.5),
        ParameterError,
        "seed must be a whole number, got 1.5",
    ),
    (
        "noise -1",
        lambda r, e, p: _ff(r, monitor_noise=-1),
        ParameterError,
        "noise_sigma must be >= 0, got -1",
    ),
    (
        "law name",
        lambda r, e, p: _ff(r, law="nope"),
        ParameterError,
        "unknown law 'nope'; known: paper",
    ),
    ("servo name", lambda r, e, p: _ff(r, servo="pid"), ParameterError, "unknown servo 'pid'"),
    (
        "estimates str",
        lambda r, e, p: _ff(r, estimates="exact"),
        ParameterError,
        "estimates must be a ffn.Estimates, got 'exact'",
    ),
    (
        "run timing str",
        lambda r, e, p: _ff(r, timing="1ms"),
        ParameterError,
        "timing must be a ffn.Timing, got '1ms'",
    ),
    (
        "tuning unknown",
        lambda r, e, p: _ff(r, law="faithful", tuning={"nope": 1}),
        ParameterError,
        "unexpected keyword argument 'nope'",
    ),
    (
        "tuning nan",
        lambda r, e, p: _ff(r, law="faithful", tuning={"bias_gain": math.nan}),
        ParameterError,
        "bias_gain must be finite",
    ),
    (
        "push frame unknown",
        lambda r, e, p: _ff(r, force=_push(frame="nope")),
        ParameterError,
        "unknown frame 'nope' on robot 'mk3s'",
    ),
    (
        "push direction 0",
        lambda r, e, p: _push(direction=(0, 0, 0)),
        ParameterError,
        "non-zero 3-vector, got [0.0, 0.0, 0.0]",
    ),
    (
        "push direction str",
        lambda r, e, p: _push(direction="abc"),
        ParameterError,
        "non-zero 3-vector, got 'abc'",
    ),
    (
        "push peak -1",
        lambda r, e, p: _push(peak_n=-1),
        ParameterError,
        "peak_n must be >= 0, got -1.0",
    ),
    ("push rise 0", lambda r, e, p: _push(rise_s=0), ParameterError, "rise_s must be > 0, got 0.0"),
    (
        "push frame 3",
        lambda r, e, p: _push(frame=3),
        ParameterError,
        "frame must be a frame's name or None, got 3",
    ),
    (
        "law servo str",
        lambda r, e, p: make_law("paper", "x", e, cf=1, cd=0, cg=0),
        ParameterError,
        "servo must be a ffn.models.ServoGains",
    ),
    (
        "law estimates of kr6",
        lambda r, e, p: make_law(
            "paper", r.servo, true_estimates(ffn.load_robot("kr6r900")), cf=1, cd=0, cg=0
        ),
        ParameterError,
        "friction estimate has 6 joints, the servo has 2",
    ),
    (
        "law needs a model",
        lambda r, e, p: _law(r, e, "faithful-model"),
        ConfigurationError,
        "needs model=",
    ),
    (
        "law limits size",
        lambda r, e, p: _law(r, e, limits=CommandLimits.create(6)),
        ParameterError,
        "limits are for 6 joints, the law has 2",
    ),
    (
        "limits negative",
        lambda r, e, p: CommandLimits.create(2, velocity_rad_s=[-1, 1]),
        ParameterError,
        "velocity_rad_s must be > 0",
    ),
    (
        "step monitor 1e12",
        lambda r, e, p: _law(r, e).step(r.home, np.zeros(2), [1e12, 0]),
        MonitorFaultError,
        "monitor fault on joint 1: reading 1e+12, beyond the",
    ),
    (
        "step q nan",
        lambda r, e, p: _law(r, e).step([np.nan, 0], np.zeros(2), np.zeros(2)),
        ParameterError,
        "q must be finite, got [nan, 0.0]",
    ),
    (
        "step complex",
        lambda r, e, p: _law(r, e).step(r.home, np.zeros(2), [1j, 0]),
        ParameterError,
        "tau_monitor must be real numbers, got dtype complex128",
    ),
    (
        "step strings",
        lambda r, e, p: _law(r, e).step(r.home, ["a", "b"], np.zeros(2)),
        ParameterError,
        "dq must be real numbers, got dtype <U1",
    ),
    (
        "step length",
        lambda r, e, p: _law(r, e).step(np.zeros(3), np.zeros(2), np.zeros(2)),
        ParameterError,
        "q must have length 2, got shape (3,)",
    ),
    (
        "step ragged",
        lambda r, e, p: _law(r, e).step([[1.0], [1.0, 2.0]], np.zeros(2), np.zeros(2)),
        ParameterError,
        "q must be 2 real numbers",
    ),
    (
        "step huge dq",
        lambda r, e, p: _law(r, e).step(r.home, [1e200, 0], np.zeros(2)),
        ParameterError,
        "inputs too large to compute with",
    ),
    (
        "amend before step",
        lambda r, e, p: _law(r, e).amend(np.zeros(2)),
        ParameterError,
        "amend() needs a step first",
    ),
    (
        "identification str",
        lambda r, e, p: from_identification("x", cf=1, cd=0, cg=0),
        ParameterError,
        "needs an Identification or an ArmModel, got 'x'",
    ),
    (
        "model missing",
        lambda r, e, p: load_estimates(p / "m.json", r),
        ConfigurationError,
        "no identified model at",
    ),
    (
        "model of ur5 for ur10",
        lambda r, e, p: _ur5_model_for_ur10(p),
        ConfigurationError,
        "for robot 'ur5', not 'ur10'",
    ),
    (
        "runs missing",
        lambda r, e, p: load_runs(p / "r.npz"),
        ParameterError,
        "saved runs not found",
    ),
    (
        "runs empty",
        lambda r, e, p: save_runs(p / "r.npz", "mk3s", []),
        ParameterError,
        "nothing to save: no runs",
    ),
    (
        "output folder as file",
        lambda r, e, p: check_output(p, what="--json"),
        FileError,
        "is a folder; give a file name",
    ),
]


def _file(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _ur5_model_for_ur10(folder: Path) -> object:
    ur5 = ffn.load_robot("ur5")
    path = save_model(folder / "ur5.json", ur5, true_estimates(ur5))
    return load_estimates(path, ffn.load_robot("ur10"))


@pytest.mark.parametrize(("label", "call", "kind", "words"), LIBRARY, ids=[c[0] for c in LIBRARY])
def test_library_bad_input(label, call, kind, words, mk3s, est, tmp_path):
    with pytest.raises(kind) as err:
        call(mk3s, est, tmp_path)
    text = str(err.value)
    assert isinstance(err.value, FfnError) and words in text and "\n" not in text


# (label, argv with {tmp}, words); each fails before any work
CLI = [
    ("demo robot", ["demo", "--robot", "ur55"], "unknown robot 'ur55'"),
    ("demo json folder", ["demo", "--exact", "--json", "{tmp}"], "is a folder; give a file name"),
    (
        "demo json under file",
        ["demo", "--exact", "--json", "{tmp}/file/x.json"],
        "file is a file, not a folder",
    ),
    (
        "demo out file",
        ["demo", "--exact", "--out", "{tmp}/file"],
        "--out {tmp}/file is a file, not a folder",
    ),
    (
        "demo html folder",
        ["demo", "--exact", "--no-plots", "--html", "{tmp}"],
        "--html {tmp} is a folder",
    ),
    (
        "demo save under file",
        ["demo", "--exact", "--no-plots", "--save", "{tmp}/file/r.npz"],
        "--save {tmp}/file/r.npz cannot be created",
    ),
    (
        "demo model missing",
        ["demo", "--no-plots", "--model", "{tmp}/none.json"],
        "no identified model at {tmp}/none.json",
    ),
    ("demo model junk", ["demo", "--no-plots", "--model", "{tmp}/file"], "{tmp}/file: not JSON"),
    (
        "demo model ur5 on ur10",
        ["demo", "--robot", "ur10", "--no-plots", "--model", "{tmp}/ur5.json"],
        "for robot 'ur5', not 'ur10'",
    ),
    (
        "demo exact and model",
        ["demo", "--exact", "--model", "{tmp}/m.json", "--no-plots"],
        "exclude each other",
    ),
    ("demo urdf junk", ["demo", "--robot", "{tmp}/junk.urdf"], "nq=0"),
    ("identify robot", ["identify", "nope"], "unknown robot 'nope'"),
    (
        "identify noise",
        ["identify", "mk3s", "--noise", "-1"],
        "--noise must be >= 0 (monitor units), got -1.0",
    ),
    (
        "identify seed",
        ["identify", "mk3s", "--seed", "-1"],
        "seed must be in 0..9223372036854775807, got -1",
    ),
    ("identify out folder", ["identify", "mk3s", "--out", "{tmp}"], "--out {tmp} is a folder"),
    (
        "identify json under file",
        ["identify", "mk3s", "--json", "{tmp}/file/r.json"],
        "--json {tmp}/file/r.json cannot be created",
    ),
    (
        "identify plots file",
        ["identify", "mk3s", "--plots", "{tmp}/file"],
        "--plots {tmp}/file is a file",
    ),
    ("bench json folder", ["bench", "--quick", "--json", "{tmp}"], "--json {tmp} is a folder"),
    (
        "bench markdown under file",
        ["bench", "--quick", "--markdown", "{tmp}/file/t.md"],
        "--markdown {tmp}/file/t.md cannot",
    ),
    (
        "bench plots file",
        ["bench", "--quick", "--plots", "{tmp}/file"],
        "--plots {tmp}/file is a file",
    ),
    (
        "bench models file",
        ["bench", "--quick", "--models", "{tmp}/file"],
        "--models {tmp}/file is a file",
    ),
    (
        "bench baseline missing",
        ["bench", "--quick", "--baseline", "{tmp}/none.json"],
        "cannot read the baseline {tmp}/none.json",
    ),
    (
        "bench baseline structure",
        ["bench", "--quick", "--baseline", "{tmp}/list.json"],
        "has no 'results' list",
    ),
    ("bench robots", ["bench", "--robots", "nope"], "unknown robot 'nope' for ffn bench"),
    ("bench laws", ["bench", "--laws", "nope"], "unknown law 'nope' for ffn bench"),
    ("bench jobs", ["bench", "--quick", "--jobs", "0"], "jobs must be a whole number >= 1, got 0"),
    ("view missing", ["view", "{tmp}/none.npz"], "saved runs not found: {tmp}/none.npz"),
    ("view junk", ["view", "{tmp}/file"], "{tmp}/file is not a file of saved runs"),
    ("view pickled", ["view", "{tmp}/pickled.npz"], "holds Python objects"),
    (
        "view runs",
        ["view", "{tmp}/r.npz", "--runs", "9"],
        "--runs [9]: {tmp}/r.npz has runs 1 to 1",
    ),
    ("view html folder", ["view", "{tmp}/r.npz", "--html", "{tmp}"], "--html {tmp} is a folder"),
    ("realtime json folder", ["realtime", "--json", "{tmp}"], "--json {tmp} is a folder"),
    ("realtime period", ["realtime", "--period", "0ms"], "got '0ms'"),
    ("realtime duration", ["realtime", "--duration", "-1"], "--duration must be > 0 s, got -1.0"),
]


@pytest.fixture(scope="module")
def cli_folder(tmp_path_factory, mk3s):
    """A folder with what the CLI cases name: a plain file, a list, models, saved runs."""
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "file").write_text("not JSON")
    (tmp / "list.json").write_text("[]")
    (tmp / "junk.urdf").write_text(JUNK_URDF)
    ur5 = ffn.load_robot("ur5")
    save_model(tmp / "ur5.json", ur5, true_estimates(ur5))
    q = np.zeros((3, 2))
    traj = Trajectory(np.arange(3.0), q, q, q, q, np.zeros((3, 3)), np.zeros((3, 3)))
    save_runs(tmp / "r.npz", "mk3s", [ReplayRun("one", traj)], joints=mk3s.joint_names)
    np.savez(tmp / "pickled.npz", header=np.array([{"format": "ffn-runs/2"}], dtype=object))
    return tmp


@pytest.mark.parametrize(("label", "argv", "words"), CLI, ids=[c[0] for c in CLI])
def test_cli_bad_input(label, argv, words, cli_folder, capsys):
    before = sorted(p.name for p in cli_folder.iterdir())
    code = main([a.format(tmp=cli_folder) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("ffn: error: ") and words.format(tmp=cli_folder) in lines[0]
    assert out == ""  # it failed before any work
    assert sorted(p.name for p in cli_folder.iterdir()) == before  # and wrote nothing


def test_the_battery_has_at_least_40_bad_inputs():
    # tests/test_files.py and tests/test_properties.py add the damaged files and the
    # random ones
    assert len(LIBRARY) + len(CLI) >= 40


# -- no poisoned state ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["faithful", "paper"])
@pytest.mark.parametrize(
    "bad",
    [
        ("q", [math.nan, 0.0]),
        ("dq", [0.0, math.inf]),
        ("tau_monitor", [1e12, 0.0]),  # a monitor fault
        ("tau_monitor", "ab"),
        ("q", [0.0, 0.0, 0.0]),
    ],
)
def test_a_rejected_step_leaves_the_law_as_it_was(mk3s, est, name, bad):
    q, dq, mon = _rest(mk3s)
    steps = [(q, dq, mon + 1.0), (q + 0.01, dq + 0.1, mon + 2.0), (q + 0.02, dq, mon)]
    seen, clean = _law(mk3s, est, name), _law(mk3s, est, name)
    for k, (qk, dqk, mk) in enumerate(steps):
        if k in (0, 1):  # a bad reading first (the case) and between two good ones
            args = {"q": qk, "dq": dqk, "tau_monitor": mk} | {bad[0]: bad[1]}
            with pytest.raises(ParameterError):
                seen.step(**args)
        np.testing.assert_array_equal(seen.step(qk, dqk, mk), clean.step(qk, dqk, mk))


def test_a_non_finite_command_resets_the_law_instead_of_poisoning_it(mk3s, est):
    law = make_law("paper", mk3s.servo, est, cf=1.0, cd=1e300, cg=0.0)  # cd tau_d overflows
    q, _, mon = _rest(mk3s)
    with pytest.raises(ParameterError, match="computed a reference that is not finite") as err:
        law.step(q, [1.0, 0.0], mon)
    assert "dq=[1.0, 0.0]" in str(err.value) and "the law was reset" in str(err.value)


def test_a_non_finite_steady_command_resets_the_faithful_law(mk3s, est):
    """The fused step's own test of its result (ffn.control.fused), past the first step."""
    law = make_law("faithful", mk3s.servo, est, cf=1.0, cd=0.0, cg=0.0)
    q, _, mon = _rest(mk3s)
    law.step(q, [1.0, 0.0], mon)
    law.set_coefficients(1.0, 1e300, 0.0)  # the target (1 - cd) tau_d: qd^2 overflows
    with pytest.raises(ParameterError, match="computed a reference that is not finite") as err:
        law.step(q, [1.0, 0.0], mon)
    assert "the law was reset" in str(err.value)


# -- the controller stays sane ------------------------------------------------------------


def test_the_monitor_limit_comes_from_the_servo_and_tightens_with_the_effort_limits(mk3s, est):
    law = _law(mk3s, est)
    s = mk3s.servo
    np.testing.assert_allclose(law.monitor_limit, s.ktau * s.kv * s.kp * np.pi / s.monitor_scale)
    law.set_limits(CommandLimits.from_robot(mk3s))
    np.testing.assert_allclose(law.monitor_limit, 3.0 * mk3s.model.effortLimit / s.monitor_scale)
    q, dq, _ = _rest(mk3s)
    with pytest.raises(MonitorFaultError, match="3 x its effort limit") as err:
        law.step(q, dq, 1.01 * law.monitor_limit)
    fault = err.value
    assert (fault.joint, fault.value) == (0, pytest.approx(1.01 * law.monitor_limit[0]))
    assert fault.limit == pytest.approx(law.monitor_limit[0])
    law.step(q, dq, 0.99 * law.monitor_limit)  # just inside: a command


def test_the_velocity_bound_acts_says_so_and_is_forgotten_at_reset(mk3s, est):
    law = make_law(
        "paper", mk3s.servo, est, cf=1.0, cd=0.0, cg=0.0, limits=CommandLimits.from_robot(mk3s)
    )
    step = law.max_reference_step_rad
    np.testing.assert_allclose(step, 4.0 * mk3s.model.velocityLimit * 1e-3)
    q, dq, mon = _rest(mk3s)
    first = law.step(q, dq, mon)
    with pytest.warns(FfnWarning, match=r"moved .* rad on joint 1 in one period.*bounded"):
        bounded = law.step(q, dq, mon - np.array([100.0, 0.0]) / mk3s.servo.monitor_scale)
    assert law.bounded_steps == 1
    assert bounded[0] - first[0] == pytest.approx(step[0])  # moved as far as the joint can
    with warnings.catch_warnings():
        warnings.simplefilter("error", FfnWarning)  # said once, counted always
        law.step(q, dq, mon + np.array([100.0, 0.0]) / mk3s.servo.monitor_scale)
    assert law.bounded_steps == 2
    law.reset()
    assert law.bounded_steps == 0
    np.testing.assert_array_equal(law.step(q, dq, mon), first)  # no bound on the first step


def test_the_bounds_leave_a_normal_run_bit_identical(mk3s, est):
    push = _push(peak_n=mk3s.demo_push_n, start_s=0.02, rise_s=0.02, release_s=0.02)
    runs, laws = [], []
    for limits in (None, CommandLimits.from_robot(mk3s)):
        law = make_law("faithful", mk3s.servo, est, cf=1.0, cd=0.0, cg=0.0, limits=limits)
        arm = SimulatedArm(mk3s, force=push)
        runs.append(run(arm, law, duration_s=0.15, kinematics=mk3s))
        laws.append(law)
    assert runs[1].stable and laws[1].bounded_steps == 0
    np.testing.assert_array_equal(runs[0].qd, runs[1].qd)


# -- nothing silent -------------------------------------------------------------------


def test_the_model_free_law_says_which_cf_it_realises(mk3s, est):
    with pytest.warns(FfnWarning, match=r"cf = 0\.3 is below .* cf_realised = 0\.5263"):
        law = make_law("faithful", mk3s.servo, est, cf=0.3, cd=0.0, cg=0.0)
    assert law.cf_realised == pytest.approx(MODEL_FREE_MIN_CF)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FfnWarning)
        assert make_law("paper", mk3s.servo, est, cf=0.3, cd=0.0, cg=0.0).cf_realised == 0.3
        assert make_law("faithful", mk3s.servo, est, cf=0.6, cd=0.0, cg=0.0).cf_realised == 0.6


def test_every_result_carries_cf_realised(mk3s):
    from ffn.bench.runs import _cf_realised
    from ffn.demo import CaseResult, realised_cf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FfnWarning)
        assert realised_cf(mk3s, cf=0.5, cd=0, cg=0) == pytest.approx(MODEL_FREE_MIN_CF)
        assert realised_cf(mk3s, cf=0.5, cd=0, cg=0, law="paper-eq8") == 0.5
        assert _cf_realised("mk3s", "faithful", 0.5, 0.0, 0.0, None) == pytest.approx(
            MODEL_FREE_MIN_CF
        )
    q = np.zeros((2, 2))
    traj = Trajectory(np.arange(2.0), q, q, q, q, np.zeros((2, 3)), np.zeros((2, 3)))
    case = CaseResult(0.5, 0, 0, traj, traj, 0.0, 0.0, 0.0, 0.0, cf_realised=MODEL_FREE_MIN_CF)
    assert case.as_dict()["cf_realised"] == MODEL_FREE_MIN_CF


# -- the loop ends cleanly: every trip names rule, joint, value and limit -----------------------


class _Glitch(SimulatedArm):
    """The simulated arm whose readings go bad after 10 ms."""

    def __init__(self, robot, what):
        super().__init__(robot)
        self.what = what

    def read_state(self):
        q, dq = super().read_state()
        if self.what == "state" and self.time_s > 0.01:
            dq[1] = math.inf
        return q, dq

    def read_torque_monitor(self):
        reading = super().read_torque_monitor()
        if self.what == "nan" and self.time_s > 0.01:
            reading[0] = math.nan
        if self.what == "fault" and self.time_s > 0.01:
            reading[1] = 1e12
        return reading


@pytest.mark.parametrize(
    ("what", "rule", "words"),
    [
        ("state", "non-finite state", "non-finite state, joint 2, inf"),
        ("nan", "non-finite monitor", "non-finite monitor, joint 1, nan"),
        ("fault", "law fault", "monitor fault on joint 2: reading 1e+12, beyond the"),
    ],
)
def test_a_bad_reading_ends_the_run_as_a_trip_with_the_recording_kept(mk3s, est, what, rule, words):
    traj = run(_Glitch(mk3s, what), _law(mk3s, est), duration_s=0.05, kinematics=mk3s)
    assert traj.trip is not None and traj.trip.rule == rule and words in traj.trip_reason
    # the arm's clock passes 0.01 s by round-off after 10 periods: the 11th sample trips
    assert traj.t.shape[0] == 11 and np.isfinite(traj.tip).all()


def test_the_arms_own_trips_name_joint_value_and_limit():
    rules = TripRules([-1.0, -1.0], [1.0, 1.0], max_following_error_rad=0.5)
    q = np.zeros(2)
    _, out = rules.check(0.1, q, q, q, np.array([0.0, 1.5]))
    assert (out.rule, out.joint, out.value, out.limit) == ("joint range", 1, 1.5, 1.0)
    assert out.reason == "joint range, joint 2, 1.5 (limit 1): reference outside"
    _, lag = rules.check(0.1, q, q, q, np.array([0.7, 0.0]))
    assert (lag.rule, lag.joint, lag.value, lag.limit) == ("following error", 0, 0.7, 0.5)


# -- clean exits --------------------------------------------------------------------------


def _default_sigint() -> None:
    """In the child before exec: SIGINT to its default, which Python turns into Ctrl-C.

    A process started with SIGINT ignored (a shell's background job, ``cmd &``) passes
    that on to its children, and Python then leaves SIGINT ignored: the demo would run on.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_exits_130_with_one_line(tmp_path):
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ffn",
            "demo",
            "--servo-profile",
            "matched",
            "--no-plots",
            "--json",
            str(tmp_path / "d.json"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ | {"PYTHONUNBUFFERED": "1"},
        preexec_fn=_default_sigint,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()  # the work has begun: identifying the arm
    assert first.startswith("identifying mk3s")
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "ffn: interrupted" and "Traceback" not in err
    assert not (tmp_path / "d.json").exists()


def test_a_warning_on_the_command_line_is_one_line(capsys, tmp_path):
    main(
        [
            "demo",
            "--servo-profile",
            "matched",
            "--exact",
            "--no-plots",
            "--law",
            "faithful",
            "--json",
            str(tmp_path / "d.json"),
        ]
    )
    err = capsys.readouterr().err
    said = [line for line in err.splitlines() if "warning" in line]
    assert said == [
        "ffn: warning: law 'faithful': cf = 0.5 is below the lowest cf it realises; it runs "
        "with cf_realised = 0.5263"
    ]
    doc = json.loads((tmp_path / "d.json").read_text())
    assert [c["cf_realised"] for c in doc["cases"]] == [pytest.approx(MODEL_FREE_MIN_CF), 1, 1]
