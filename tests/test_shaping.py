"""The faithful law's band limits (ffn.control.shaping): against SciPy, on an elastic arm."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from scipy import signal

from ffn.control import from_identification
from ffn.control.faithful import FaithfulLaw
from ffn.control.shaping import (
    DAMPING_CORNER_HZ,
    DELAYED_DAMPING_CORNER_HZ,
    FORCE_FILTER_HZ,
    BandLimits,
    default_damping_corner,
)
from ffn.demo import demo_push
from ffn.errors import ParameterError
from ffn.ident import commission
from ffn.sim import run_forcefree, true_estimates
from ffn.sim.forces import Shifted
from ffn.sim.profiles import build_arm, profile, profile_estimates
from ffn.sim.run import run_on_arm
from ffn.timing import Timing


def _law(robot, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cf = 0.5 below the model-free law's lowest cf
        return FaithfulLaw(robot.servo, true_estimates(robot), cf=0.5, cd=0.5, cg=0.0, **kw)


def test_filter_states_follow_scipy_lfilter(kr6):
    """The kernel's sections are SciPy's Butterworth sections, run as lfilter runs them."""
    run = run_forcefree(
        kr6, cf=1.0, cd=0.5, cg=0.0, duration_s=0.2, force=demo_push(kr6), law="paper"
    )
    law = _law(kr6)
    fs = 1.0 / law.period_s
    hb, ha = signal.butter(2, DAMPING_CORNER_HZ, btype="highpass", fs=fs)
    lb, la = signal.butter(2, FORCE_FILTER_HZ, btype="lowpass", fs=fs)
    n = kr6.nq
    estimates = []
    for i in range(run.q.shape[0]):
        law.step(run.q[i], run.dq[i], run.tau_monitor[i])
        estimates.append(law.external_torque_estimate())
        for j in range(n):
            dq = run.dq[: i + 1, j]
            _, zf = signal.lfilter(hb, ha, dq, zi=signal.lfilter_zi(hb, ha) * dq[0])
            got = law.bands.state[[j, n + j]]
            np.testing.assert_allclose(got, zf, rtol=1e-9, atol=1e-12 * max(1.0, abs(dq).max()))
            f = np.array(estimates)[:, j]
            _, zf = signal.lfilter(lb, la, f, zi=np.zeros(2))
            got = law.bands.state[[2 * n + j, 3 * n + j]]
            np.testing.assert_allclose(got, zf, rtol=1e-9, atol=1e-12 * max(1.0, abs(f).max()))


def test_corners_off_give_the_law_before_them(mk3s):
    """Corners of 0: no filter state moves, and the reference differs from the default's."""
    run = run_forcefree(
        mk3s, cf=1.0, cd=0.0, cg=0.0, duration_s=0.2, force=demo_push(mk3s), law="paper"
    )
    off = _law(mk3s, damping_corner_hz=0.0, force_filter_hz=0.0)
    on = _law(mk3s)
    differ = False
    for i in range(run.q.shape[0]):
        a = off.step(run.q[i], run.dq[i], run.tau_monitor[i])
        b = on.step(run.q[i], run.dq[i], run.tau_monitor[i])
        differ |= not np.array_equal(a, b)
    assert not off.bands.state.any()
    assert off.bands.flags(off.force_gain) == 0
    assert differ


def test_default_corner_is_capped_below_nyquist(mk3s):
    law = FaithfulLaw(mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.0, cg=0.0, timing=Timing(8e-3))
    assert law.bands.damping_corner_hz == pytest.approx(0.25 / 8e-3)  # half of Nyquist
    assert law.bands.force_filter_hz == FORCE_FILTER_HZ


@pytest.mark.parametrize(
    ("delay", "corner"), [(0, 60.0), (1, 40.0), (2, 40.0), (3, 30.0), (5, 20.0)]
)
def test_default_corner_falls_with_a_longer_delay(mk3s, delay, corner):
    """60 Hz without a reference delay, 40 Hz at one or two periods, then 3 / (d + 1) of
    that; a given corner stays."""
    assert default_damping_corner(delay) == pytest.approx(corner)
    law = FaithfulLaw(
        mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.0, cg=0.0, reference_delay=delay
    )
    assert law.bands.damping_corner_hz == pytest.approx(corner)
    given = FaithfulLaw(
        mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.0, cg=0.0, reference_delay=delay,
        damping_corner_hz=55.0,
    )  # fmt: skip
    assert given.bands.damping_corner_hz == 55.0


def test_two_periods_of_delay_on_elastic_gears_run(kr6):
    """The `matched` KR 6 with elastic gears and two periods of reference delay, demo push:
    the default law runs at cf = 1 (commissioned servo, the profile's own estimates). With
    the one-period corner of 60 Hz it trips (A2, 0.3-0.4 s in; A3 at 0.14-0.18 s before
    the realisation error was measured against the model's intent)."""
    prof = dataclasses.replace(
        profile("matched"),
        name="test",
        reference_delay_periods=2,
        physics="mujoco",
        integrator="implicitfast",
        physics_substeps=2,
        gear_elasticity=True,
    )
    model = commission(kr6, build_arm(kr6, prof)).arm_model(profile_estimates(kr6, prof))
    assert model.reference_delay == 2
    push = demo_push(kr6)
    trips = {}
    for name, kw in (("60 Hz", {"damping_corner_hz": DAMPING_CORNER_HZ}), ("default", {})):
        law = from_identification(model, cf=1.0, cd=0.0, cg=0.0, **kw)
        arm = build_arm(kr6, prof, force=Shifted(push, 0.5))
        trips[name] = run_on_arm(arm, law, 0.6, preroll_s=0.5).trip
    assert trips["60 Hz"] is not None, "the 60 Hz corner no longer trips here"
    assert trips["default"] is None, trips["default"]


@pytest.mark.parametrize("value", [-1.0, 500.0, float("nan"), float("inf")])
def test_bad_corner_names_value_and_range(value):
    with pytest.raises(ParameterError, match=r"damping_corner_hz must be 0 \(off\) or in"):
        BandLimits(np.ones(2), 1e-3, value, None)
    with pytest.raises(ParameterError, match="force_filter_hz"):
        BandLimits(np.ones(2), 1e-3, None, value)


def test_band_limits_keep_an_elastic_arm_stable(kr6):
    """Random draw 0 (elastic gears, delays, filters): cf = 0.5 diverges in 7 ms without the
    force filter and runs with it; measured here with the commissioned servo and the draw's
    own friction and gravity as its monitor reports them."""
    prof = profile("random", 0)
    model = commission(kr6, build_arm(kr6, prof)).arm_model(profile_estimates(kr6, prof))
    trips = {}
    for name, kw in (("off", {"force_filter_hz": 0.0}), ("on", {})):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            law = from_identification(model, cf=0.5, cd=0.0, cg=0.0, **kw)
        traj = run_on_arm(build_arm(kr6, prof), law, 0.1, preroll_s=0.5)
        trips[name] = traj.trip
    assert trips["off"] is not None and trips["off"].time_s < 0.02, trips["off"]
    assert trips["on"] is None, trips["on"]


def test_profile_estimates_are_what_the_monitor_reads_at_rest(kr6):
    """A held arm's reading (scale x monitor) is the profile estimate's gravity there: the
    torque constant off nominal scales it, the bias adds; on `matched` nothing changes."""
    same, exact = profile_estimates(kr6, "matched"), true_estimates(kr6)
    assert same.friction == exact.friction
    assert np.array_equal(same.gravity.a, exact.gravity.a)
    assert np.array_equal(same.gravity.b, exact.gravity.b)
    prof = dataclasses.replace(
        profile("matched"), name="test", ktau_error=0.08, monitor_bias_fraction=0.01
    )
    est = profile_estimates(kr6, prof)
    arm = build_arm(kr6, prof)
    q0 = np.array(kr6.home) + 0.2
    arm.reset(q0)
    for _ in range(4000):  # 4 s: several integral times Ti
        arm.write_reference(q0)
        arm.wait()
    q, _ = arm.read_state()
    reading = kr6.servo.monitor_scale * arm.read_torque_monitor()
    expected = est.gravity.torque(q)
    scale = np.abs(true_estimates(kr6).gravity.torque(q)).max()
    np.testing.assert_allclose(reading, expected, atol=2e-4 * scale)
    # and not the robot file's: the effect is large against the tolerance
    assert np.abs(reading - true_estimates(kr6).gravity.torque(q)).max() > 0.02 * scale


def test_one_period_of_delay_on_soft_gears_runs(kr6):
    """Random draw 57 (one period of reference delay, gears at 0.64 of their nominal
    stiffness, monitor noise 1 % of the largest gravity torque), demo push at (1, 0, 0): with
    a 60 Hz corner A2 and A3 oscillate at about 40 Hz, growing until the supervisor trips
    them 0.56 s in; with the default of one period's delay, 40 Hz, it runs."""
    prof = profile("random", 57)
    model = commission(kr6, build_arm(kr6, prof)).arm_model(profile_estimates(kr6, prof))
    assert model.reference_delay == 1
    push = demo_push(kr6)
    trips = {}
    for name, kw in (("60 Hz", {"damping_corner_hz": DAMPING_CORNER_HZ}), ("default", {})):
        law = from_identification(model, cf=1.0, cd=0.0, cg=0.0, **kw)
        assert name != "default" or law.bands.damping_corner_hz == DELAYED_DAMPING_CORNER_HZ
        arm = build_arm(kr6, prof, force=Shifted(push, 0.5))
        trips[name] = run_on_arm(arm, law, 0.6, preroll_s=0.5).trip
    assert trips["60 Hz"] is not None, "the 60 Hz corner no longer trips here"
    assert trips["default"] is None, trips["default"]
