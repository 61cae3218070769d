"""The linear analysis of the literal law (ffn.analysis) against the simulated MK3S.

The one-period map predicts where the literal law's held-reference mode leaves the unit
circle and how fast it grows or decays; these tests check that against the simulator,
on both sides of the boundary, so that a wrong derivation (or a changed simulator) fails.
docs/literal_law.md has the full sweep (benchmarks/literal_sweep.py).
"""

import inspect
import math

import numpy as np
import pytest

from ffn.analysis import (
    coupled_fast_modes,
    coupled_loop_matrix,
    critical_cf,
    fast_mode,
    fast_pole_estimate,
    joint_loops,
    literal_loop_modes,
)
from ffn.control.forcefree import ForceFreeController
from ffn.demo import demo_push
from ffn.errors import ParameterError
from ffn.sim import SimulatedArm, run_forcefree, true_estimates

_PARAM = inspect.signature(SimulatedArm).parameters.get("monitor_sampling")
#: What run_forcefree's monitor reads (SimulatedArm's default; the last servo step's
#: torque before the option existed).
SIM_SAMPLING = "last" if _PARAM is None else str(_PARAM.default)


def _sampling_kw(sampling):
    return {} if _PARAM is None else {"monitor_sampling": sampling}


def _kick_rate(robot, cf, period_s, sampling, joint=0, delta=1e-5, duration_s=0.1):
    """Rate [1/s] of the held-reference mode after a one-period kick of one reference."""
    arm = SimulatedArm(robot, controller_period_s=period_s, **_sampling_kw(sampling))
    est = true_estimates(robot)
    law = ForceFreeController(
        robot.servo,
        est.friction,
        est.gravity,
        cf=cf,
        cd=0.0,
        cg=0.0,
        period_s=period_s,
        law="paper",
    )
    e = []
    for k in range(round(duration_s / period_s)):
        q, dq = arm.read_state()
        qd = law.step(q, dq, arm.read_torque_monitor())
        if k == 5:
            qd[joint] += delta
        e.append(qd[joint] - q[joint])
        arm.write_reference(qd)
        arm.wait()
    a = np.abs(np.diff(np.array(e), 2))[6:]
    # keep the samples before the oscillation falls below 1e-3 of its start or grows 1e4-fold
    keep = (a > 1e-3 * a[0]) & (a < 1e4 * a[0])
    stop = np.argmin(keep) if not keep.all() else a.size
    t = period_s * np.arange(stop)
    return float(np.polyfit(t, np.log(a[:stop]), 1)[0])


def _predicted_rate(robot, cf, period_s, sampling, joint=0):
    ev, shares = coupled_fast_modes(
        robot,
        cf=cf,
        cd=0.0,
        cg=0.0,
        controller_period_s=period_s,
        monitor_sampling=sampling,
        at_rest=True,
    )
    own = int(np.argmax(shares[:, joint]))
    return math.log(abs(ev[own])) / period_s


@pytest.mark.parametrize("sampling", ["mean", "last"])
@pytest.mark.parametrize("period_s", [1e-3, 4e-3])
def test_closed_form_boundary_matches_the_map(mk3s, sampling, period_s):
    jl = joint_loops(mk3s)[0]
    closed = critical_cf(jl, controller_period_s=period_s, monitor_sampling=sampling)
    kw = {"cd": 0.0, "cg": 0.0, "controller_period_s": period_s, "monitor_sampling": sampling}
    # the closed form leaves out what the position gain does within the period, a relative
    # error of order Kp x period (2.5 % at 1 ms, 10 % at 4 ms)
    tol = jl.kp * period_s
    # the map's fast mode is outside the circle just below the closed-form limit, inside above
    assert abs(fast_mode(jl, cf=(1 - tol) * closed, **kw)) > 1.0
    assert abs(fast_mode(jl, cf=(1 + tol) * closed, **kw)) < 1.0
    for cf in (0.5, 1.0, 2.0):
        est = fast_pole_estimate(jl, cf=cf, controller_period_s=period_s, monitor_sampling=sampling)
        assert fast_mode(jl, cf=cf, **kw).real == pytest.approx(est, rel=tol)


def test_one_servo_step_per_period_gives_the_idealised_pole(mk3s):
    # gamma = 1 when the servo runs at the controller period: docs/servo.md's z = -1/cf
    jl = joint_loops(mk3s)[0]
    for cf in (0.5, 1.0, 2.0):
        est = fast_pole_estimate(jl, cf=cf, controller_period_s=1e-3, servo_period_s=1e-3)
        assert est == pytest.approx(-1.0 / cf)
    assert critical_cf(jl, controller_period_s=1e-3, servo_period_s=1e-3) == pytest.approx(1.0)


def test_every_posture_is_an_equilibrium_when_weightless(mk3s):
    jl = joint_loops(mk3s)[0]
    modes = literal_loop_modes(jl, cf=1.0, cd=0.0, cg=0.0)
    assert modes.shape == (4,)  # the eigenvalue 1 of the equilibrium family is left out


@pytest.mark.parametrize(
    ("cf", "period_s"),
    [(0.8, 1e-3), (1.0, 1e-3), (0.4, 4e-3), (1.0, 4e-3)],
)
def test_kick_rate_matches_the_coupled_map(mk3s, cf, period_s):
    for sampling in ("mean", "last") if _PARAM is not None else ("last",):
        predicted = _predicted_rate(mk3s, cf, period_s, sampling)
        measured = _kick_rate(mk3s, cf, period_s, sampling)
        assert abs(predicted) > 20.0  # a rate the kick can time (not a marginal case)
        assert measured == pytest.approx(predicted, rel=0.1)


@pytest.mark.parametrize(
    ("cf", "period_s", "filter_s"),
    [
        (0.85, 1e-3, 0.0),  # below the boundary (0.945 with the mean monitor, 0.89 last)
        (1.0, 1e-3, 0.0),
        (0.5, 4e-3, 0.0),  # below 0.76 (mean), 0.56 (last)
        (1.0, 4e-3, 0.0),
        (0.5, 1e-3, 0.0),
        (0.5, 1e-3, 5e-3),  # a 5 ms monitor filter stabilises cf = 0.5 (docs/servo.md)
    ],
)
def test_push_run_trips_exactly_where_predicted(mk3s, cf, period_s, filter_s):
    ev, _ = coupled_fast_modes(
        mk3s,
        cf=cf,
        cd=0.0,
        cg=0.0,
        controller_period_s=period_s,
        monitor_filter_s=filter_s,
        monitor_sampling=SIM_SAMPLING,
    )
    growth = math.log(np.abs(ev).max()) / period_s
    assert abs(growth) > 20.0  # clear of the boundary: trips within the run or settles
    run = run_forcefree(
        mk3s,
        cf=cf,
        cd=0.0,
        cg=0.0,
        duration_s=0.4,
        force=demo_push(mk3s),
        controller_period_s=period_s,
        monitor_filter_s=filter_s,
        law="paper",
    )
    assert run.stable == (growth < 0.0)


@pytest.mark.parametrize("cd", [0.0, 1.0])
def test_slow_drift_at_rest_matches_the_map(mk3s, cd):
    # after a kick, the slowest mode: it grows at cd = 0 (+0.22 /s) and decays at cd = 1
    arm = SimulatedArm(mk3s, **_sampling_kw(SIM_SAMPLING))
    est = true_estimates(mk3s)
    law = ForceFreeController(
        mk3s.servo, est.friction, est.gravity, cf=1.0, cd=cd, cg=0.0, law="paper"
    )
    q0 = []
    for k in range(6000):
        q, dq = arm.read_state()
        qd = law.step(q, dq, arm.read_torque_monitor())
        if k == 5:
            qd[0] += 1e-4
        q0.append(q[0])
        arm.write_reference(qd)
        arm.wait()
    speed = np.abs(np.diff(np.array(q0)))
    t = 1e-3 * np.arange(speed.size)
    sel = (t > 1.0) & (t < 5.5)  # after the other slow modes (-1.7 /s and faster) faded
    measured = np.polyfit(t[sel], np.log(speed[sel]), 1)[0]
    a = coupled_loop_matrix(
        mk3s, cf=1.0, cd=cd, cg=0.0, monitor_sampling=SIM_SAMPLING, at_rest=True
    )
    ev = np.linalg.eigvals(a)
    ev = ev[np.abs(ev - 1.0) > 1e-7]  # every posture is an equilibrium
    predicted = math.log(np.abs(ev).max()) / 1e-3
    assert abs(predicted) > 0.1
    assert measured == pytest.approx(predicted, rel=0.05)


def test_bad_sampling_is_refused(mk3s):
    jl = joint_loops(mk3s)[0]
    with pytest.raises(ParameterError, match="monitor_sampling"):
        critical_cf(jl, monitor_sampling="peak")
