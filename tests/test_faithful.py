"""The faithful law on the P-PI servo: fidelity to eq. (6), stability, rest, model-freedom."""

import numpy as np
import pinocchio as pin
import pytest

from ffn.control import LAWS, make_law
from ffn.control.faithful import (
    MAX_MODEL_FREE_FORCE_GAIN,
    MODEL_FREE_MIN_CF,
    FaithfulLaw,
)
from ffn.control.faithful_model import FaithfulModelLaw
from ffn.control.servo_model import period_means
from ffn.demo import PAPER_CASES, demo_push, run_demo
from ffn.errors import ConfigurationError, ParameterError
from ffn.metrics import nrmse
from ffn.records import Estimates
from ffn.sim import run_forcefree, run_ideal, true_estimates
from ffn.timing import Timing

#: The issue's fidelity bound for the paper's cases (issue 4, item 2).
NRMSE_BOUND = 0.05
#: The issue's rest bound: tip drift over 10 s with no force [mm].
DRIFT_BOUND_MM = 1.0


@pytest.fixture(scope="module")
def mk3s_demo(mk3s):
    return run_demo(mk3s, law="faithful")


def test_registered_beside_the_literal_law():
    assert {"paper", "paper-eq8", "faithful", "faithful-model"} <= set(LAWS)


@pytest.mark.parametrize("case", [c for c in PAPER_CASES if c[0] == 1.0])
def test_mk3s_cf_one_cases_follow_eq6(mk3s_demo, case):
    """(1, 0, 0) and (1, 0.5, 0): model-free and within the bound at 1 ms."""
    (result,) = [c for c in mk3s_demo.cases if (c.cf, c.cd, c.cg) == case]
    assert result.stable
    assert result.nrmse <= NRMSE_BOUND


def test_mk3s_light_case_is_stable_and_beats_the_literal_law(mk3s_demo, mk3s):
    """(0.5, 0, 0): the model-free law is stable where the literal law diverges.

    Its worst-joint nrmse does not meet the bound: the elbow's small motion in eq. (6)
    comes from the coupling inertia and Coriolis terms scaled by 1/cf, which no model-free
    law can scale (docs/faithful.md). The shoulder, which carries the motion, is close.
    """
    (result,) = [c for c in mk3s_demo.cases if c.cf == 0.5]
    assert result.stable
    # the bound's own effect, without the force filter's lag (ffn.control.shaping), which
    # slows the shoulder's start further: measured 0.21 of eq. (6)'s motion with it
    (result,) = run_demo(
        mk3s, law="faithful", cases=((0.5, 0.0, 0.0),), tuning={"force_filter_hz": 0.0}
    ).cases
    literal = run_demo(mk3s, law="paper", cases=((0.5, 0.0, 0.0),)).cases[0]
    assert not literal.stable
    err = np.sqrt(np.mean((result.realised.q - result.ideal.q) ** 2, axis=0))
    ref = np.sqrt(np.mean((result.ideal.q - result.ideal.q[0]) ** 2, axis=0))
    shoulder = err[0] / ref[0]
    # the gain bound makes cf = 0.5 feel as MODEL_FREE_MIN_CF on the diagonal: a coasting
    # joint then travels 0.5 / MODEL_FREE_MIN_CF of eq. (6)'s distance
    predicted = 1.0 - 0.5 / MODEL_FREE_MIN_CF
    assert shoulder == pytest.approx(predicted, abs=0.02)


def test_mk3s_light_case_model_based_variant_meets_the_bound(mk3s):
    result = run_demo(mk3s, law="faithful-model", cases=((0.5, 0.0, 0.0),)).cases[0]
    assert result.nrmse <= NRMSE_BOUND


def test_six_axis_arm_follows_eq6(kr6):
    """The KR 6 at (1, 0, 0), the demo push, 1 ms."""
    result = run_demo(kr6, law="faithful", cases=((1.0, 0.0, 0.0),)).cases[0]
    assert result.stable
    assert result.nrmse <= NRMSE_BOUND


@pytest.mark.parametrize(("cf", "cd", "cg"), [(0.2, 0.0, 0.0), (5.0, 0.0, 0.0), (0.2, 1.0, 1.0)])
def test_corner_coefficients_are_stable_at_four_milliseconds(mk3s, kr6, cf, cd, cg):
    for robot in (mk3s, kr6):
        traj = run_forcefree(
            robot,
            cf=cf,
            cd=cd,
            cg=cg,
            duration_s=0.3,
            force=demo_push(robot),
            law="faithful",
            timing=Timing(4e-3),
        )
        assert traj.stable, (robot.name, traj.trip_reason)
        assert np.abs(traj.qd - traj.q).max() < 0.2  # far from the runner's 0.5 rad trip


@pytest.mark.parametrize("case", [(0.5, 0.0, 0.0), (1.0, 0.5, 0.0)])
def test_rest_drift_below_one_millimetre(mk3s, case):
    """Both of the law's paths (external-torque feedback, friction shaping), 10 s at rest."""
    cf, cd, cg = case
    traj = run_forcefree(mk3s, cf=cf, cd=cd, cg=cg, duration_s=10.0, law="faithful")
    drift_mm = 1e3 * np.linalg.norm(traj.tip - traj.tip[0], axis=1).max()
    assert traj.stable
    assert drift_mm < DRIFT_BOUND_MM


def test_mean_torque_model_matches_a_direct_simulation(mk3s):
    """period_means against the servo and a one-joint inertia Ktau stepped by hand."""
    servo = mk3s.servo
    period, dt = 4e-3, 2.5e-4
    w, _, _, _ = period_means(servo, Timing(period, dt))
    e0, v0, z0, r = np.array([0.01, -0.02]), np.array([0.3, -0.1]), np.array([0.2, 0.1]), 5.0
    e, v, z, total = e0.copy(), v0.copy(), z0.copy(), np.zeros(2)
    for _ in range(round(period / dt)):
        e_v = servo.kp * e - v
        tau = servo.ktau * servo.kv * (e_v + z)
        total += tau
        z = z + dt / servo.ti * e_v
        v = v + dt * (tau + r) / servo.ktau
        e = e - dt * v
    expected = total / round(period / dt)
    np.testing.assert_allclose(w[0] * e0 + w[1] * v0 + w[2] * z0 + w[3] * r, expected, rtol=1e-12)


def test_holds_a_settled_arm_exactly(mk3s):
    """At rest with the servo holding gravity, the first command is the posture itself."""
    est = true_estimates(mk3s)
    c = make_law("faithful", mk3s.servo, est, cf=1, cd=0, cg=0)
    q = mk3s.home
    g = est.gravity.torque(q)
    qd = c.step(q, np.zeros(2), g / mk3s.servo.monitor_scale)
    np.testing.assert_allclose(qd, q, atol=1e-12)


def test_model_free_law_reads_no_inertia(mk3s):
    """Scrambled masses and inertias in the model change nothing the model-free law does."""
    est = true_estimates(mk3s)
    rng = np.random.default_rng(1)
    inputs = [(mk3s.home + rng.normal(0, 0.1, 2), rng.normal(0, 0.5, 2), rng.normal(0, 0.3, 2))]
    inputs += [(q + 1e-3, dq * 0.9, m * 1.1) for q, dq, m in inputs]

    def commands(gravity):
        c = make_law(
            "faithful", mk3s.servo, Estimates(est.friction, gravity), cf=0.5, cd=0.3, cg=0.2
        )
        return [c.step(q, dq, m) for q, dq, m in inputs]

    before = commands(est.gravity)
    model = mk3s.model
    saved = [model.inertias[j].copy() for j in range(1, model.njoints)]
    try:
        for j in range(1, model.njoints):
            model.inertias[j] = pin.Inertia.Random()
        after = commands(est.gravity)
    finally:
        for j, inertia in enumerate(saved, start=1):
            model.inertias[j] = inertia
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)


def test_model_free_force_gain_is_bounded(mk3s):
    est = true_estimates(mk3s)
    law = FaithfulLaw(mk3s.servo, est, cf=0.2, cd=0, cg=0)
    assert law.force_gain == MAX_MODEL_FREE_FORCE_GAIN
    assert law.cf_realised == pytest.approx(MODEL_FREE_MIN_CF)
    heavy = FaithfulLaw(mk3s.servo, est, cf=5, cd=0, cg=0)
    assert heavy.force_gain == pytest.approx(1 / 5 - 1)
    assert heavy.cf_realised == pytest.approx(5)
    # the bound is a constructor argument, not a module global
    loose = FaithfulLaw(mk3s.servo, est, cf=0.2, cd=0, cg=0, max_force_gain=4.0)
    assert loose.force_gain == pytest.approx(4.0)


def test_bad_configuration_raises(mk3s):
    est = true_estimates(mk3s)
    with pytest.raises(ConfigurationError, match="needs model="):
        make_law("faithful-model", mk3s.servo, est, cf=1, cd=0, cg=0)
    with pytest.raises(ParameterError, match="whole multiple of the servo period"):
        make_law("faithful", mk3s.servo, est, cf=1, cd=0, cg=0, timing=Timing(1e-3, 3e-4))
    c = make_law("faithful", mk3s.servo, est, cf=1, cd=0, cg=0)
    with pytest.raises(ParameterError, match="dq must be finite"):
        c.step(mk3s.home, [np.nan, 0.0], [0.0, 0.0])


@pytest.mark.parametrize("model_based", [False, True])
def test_the_step_matrix_is_its_linear_part(kr6, model_based):
    """The matrix the step multiplies by equals the readable linear_part, for any state."""
    est = true_estimates(kr6)
    kw = {"cf": 0.5, "cd": 0.2, "cg": 0.1, "timing": Timing(4e-3)}
    law = (
        FaithfulModelLaw(kr6.servo, est, model=kr6.model, **kw)
        if model_based
        else FaithfulLaw(kr6.servo, est, **kw)
    )
    state = np.random.default_rng(2).normal(size=law._linear.shape[1])
    np.testing.assert_allclose(
        law._linear @ state, law.linear_part(state).ravel(), rtol=1e-10, atol=1e-9
    )


def test_monitor_noise_is_averaged_not_latched(mk3s):
    """Noisy monitor (3e-3 units, 0.17 N·m), friction felt: within the rest bound over 10 s.

    The integral state is re-anchored on the monitor over MONITOR_TIME_CONSTANT_S. Taken from
    the first reading alone, that reading's noise stays as a constant torque error: 3.3 mm
    of creep in 10 s here (docs/faithful.md), against 0.39 mm averaged.
    """
    traj = run_forcefree(
        mk3s, cf=1.0, cd=0.5, cg=0.0, duration_s=10.0, law="faithful", monitor_noise=3e-3
    )
    drift_mm = 1e3 * np.linalg.norm(traj.tip - traj.tip[0], axis=1).max()
    assert drift_mm < DRIFT_BOUND_MM


def test_a_last_sample_monitor_is_read_as_such(mk3s):
    """With a monitor that reports the last servo sample, the law still follows eq. (6)."""
    push = demo_push(mk3s)
    kw = {"cf": 1.0, "cd": 0.0, "cg": 0.0, "duration_s": 0.6, "force": push}
    real = run_forcefree(mk3s, law="faithful", timing=Timing(monitor_sampling="last"), **kw)
    ideal = run_ideal(mk3s, **kw)
    assert nrmse(real, ideal) <= NRMSE_BOUND
