"""Identification (section 2.4): the fits against synthetic data, then the whole procedure
on the simulated arm against the simulated arm's physics."""

import json

import numpy as np
import pytest

import ffn
from ffn.demo import run_demo
from ffn.errors import ConfigurationError, ParameterError
from ffn.ident import (
    fit_friction,
    fit_gravity,
    fit_time_constant,
    identify,
    load_estimates,
    save_model,
    select_postures,
)
from ffn.ident.report import (
    errors_pct,
    identification_report,
    largest_gravity_torque_monitor,
)
from ffn.sim import true_estimates

# -- the fits, on data with known answers ----------------------------------------------------


def test_time_constant_fit_recovers_a_known_decay_shared_by_records():
    t = np.arange(0.0, 3.0, 1e-3)
    rng = np.random.default_rng(1)
    records = [
        (t, 2.0 + 0.5 * np.exp(-t / 0.45) + rng.normal(0, 1e-3, t.shape)),
        (t, -1.0 - 0.8 * np.exp(-t / 0.45) + rng.normal(0, 1e-3, t.shape)),
    ]
    fit = fit_time_constant(records)
    assert fit.time_constant == pytest.approx(0.45, rel=5e-3)
    assert fit.amplitudes == pytest.approx((0.5, -0.8), rel=1e-2)
    assert fit.residual_rms == pytest.approx(1e-3, rel=0.1)
    # the standard error is honest: the estimate lies within a few of them of the truth
    assert 0 < fit.time_constant_std < 5e-3 * 0.45
    assert abs(fit.time_constant - 0.45) < 4 * fit.time_constant_std


def test_gravity_fit_is_exact_on_noise_free_data(mk3s):
    reg = mk3s.gravity_regressor()
    rng = np.random.default_rng(2)
    a, b = np.array([3.0, -1.5]), np.array([0.2, -0.1])
    qs = rng.uniform(-2, 2, (8, 2))
    fit = fit_gravity([reg(q) for q in qs], [reg(q) @ a + b for q in qs])
    np.testing.assert_allclose(fit.a, a, atol=1e-12)
    np.testing.assert_allclose(fit.b, b, atol=1e-12)
    assert fit.residual_rms.max() < 1e-12


def test_gravity_fit_refuses_too_few_postures(mk3s):
    reg = mk3s.gravity_regressor()
    q = np.zeros(2)
    with pytest.raises(ParameterError, match="2 equations for 4 unknowns"):
        fit_gravity([reg(q)], [np.zeros(2)])


def test_d_optimal_postures_are_better_conditioned_than_random_ones(kr6):
    reg = kr6.gravity_regressor()
    rng = np.random.default_rng(3)
    cands = [reg(q) for q in rng.uniform(-1.5, 1.5, (200, 6))]
    chosen = select_postures(cands, 10)
    assert len(set(chosen)) == 10
    design = lambda idx: np.vstack([np.hstack([cands[i], np.eye(6)]) for i in idx])  # noqa: E731
    assert np.linalg.cond(design(chosen)) < np.linalg.cond(design(range(10)))


def test_friction_fit_is_exact_on_noise_free_data():
    v = np.array([-0.6, -0.2, -0.1, 0.1, 0.3, 0.6])
    fit = fit_friction(v, 0.8 * v + 0.05 * np.sign(v))
    assert (fit.viscous, fit.coulomb) == pytest.approx((0.8, 0.05), abs=1e-12)


# -- the whole procedure on the simulated MK3S -----------------------------------------------


@pytest.fixture(scope="module")
def mk3s_ident():
    robot = ffn.load_robot("mk3s")
    return robot, identify(robot)


def _check_errors(robot, ident, limit_pct, mu_limit_pct):
    err = errors_pct(ident, true_estimates(robot))
    for key in ("viscous", "a", "b", "time_constants"):
        assert max(abs(e) for e in err[key]) < limit_pct, (key, err[key])
    assert max(abs(e) for e in err["coulomb"]) < mu_limit_pct, err["coulomb"]


def test_mk3s_identification_is_within_2_percent_of_the_physics(mk3s_ident):
    """The paper's table (section 3.2), from the simulated arm's own physics: D and mu from its
    friction, a from its URDF's masses, b from its offsets, T from its servo loops."""
    robot, ident = mk3s_ident
    truth = identification_report(robot, ident, true_estimates(robot))["truth"]
    np.testing.assert_allclose(truth["friction"]["viscous"], [0.345, 0.141], rtol=1e-9)
    np.testing.assert_allclose(truth["gravity"]["a"], [0.114, 0.041], rtol=1e-4)
    np.testing.assert_allclose(truth["gravity"]["time_constants"], [0.6, 0.5], rtol=1e-9)
    _check_errors(robot, ident, 2.0, 2.0)
    assert ident.gravity_fit.condition_number < 10
    assert ident.heldout_residual_pct < 0.1


def test_mk3s_slow_passes_keep_eq3_on_the_tanh_friction(mk3s_ident):
    """The simulated arm's friction is eq. (3) with a smooth sign: the Stribeck test rejects
    the rise on every joint, and the estimate is eq. (3) from the constant-velocity passes."""
    _, ident = mk3s_ident
    for f in ident.friction:
        assert f.stribeck is not None and not f.stribeck.accepted, f.stribeck
        assert f.slow_speed.shape[0] > 0
    friction = ident.estimates().friction
    assert type(friction) is ffn.models.FrictionModel
    np.testing.assert_array_equal(friction.viscous, [f.fit.viscous for f in ident.friction])


def test_mk3s_identification_with_monitor_noise(mk3s):
    sigma = 0.01 * largest_gravity_torque_monitor(
        mk3s, true_estimates(mk3s).gravity
    )  # 1 % of the largest gravity torque
    ident = identify(mk3s, noise_sigma=sigma, seed=4)
    _check_errors(mk3s, ident, 5.0, 10.0)
    assert not any(f.has_stribeck for f in ident.friction)  # no rise from noise


def test_mk3s_sine_parameters_fitted_freely_are_zero(mk3s_ident):
    """The check of the paper's C(q): the sine columns' parameters come out near zero."""
    _, ident = mk3s_ident
    free = ident.unrestricted
    largest = max(abs(v) for v in free.values())
    assert abs(free["m*cz[joint1]"]) < 0.01 * largest
    assert abs(free["m*cz[joint2]"]) < 0.01 * largest


def test_identified_model_file_round_trip_and_refusals(mk3s_ident, tmp_path, kr6):
    robot, ident = mk3s_ident
    est = ident.estimates()
    path = save_model(tmp_path / "m.json", robot, est)
    back = load_estimates(path, robot)
    np.testing.assert_array_equal(back.friction.viscous, est.friction.viscous)
    np.testing.assert_array_equal(back.gravity.a, est.gravity.a)
    np.testing.assert_array_equal(back.gravity.time_constants, est.gravity.time_constants)
    with pytest.raises(ConfigurationError, match="for joints"):
        load_estimates(path, kr6)
    doc = json.loads(path.read_text())
    doc["gravity"]["a"] = [1.0]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match="gravity parameters a"):
        load_estimates(tmp_path / "bad.json", robot)
    with pytest.raises(ConfigurationError, match="no identified model"):
        load_estimates(tmp_path / "missing.json", robot)


# -- a 6-axis industrial arm ------------------------------------------------------------------


@pytest.fixture(scope="module")
def kr6_ident():
    robot = ffn.load_robot("kr6r900")
    return robot, identify(robot)


def test_kr6_gravity_prediction_on_held_out_postures_is_below_1_percent(kr6_ident):
    kr6, ident = kr6_ident
    assert ident.heldout_residual_pct < 1.0
    err = errors_pct(ident, true_estimates(kr6))
    assert max(abs(e) for e in err["viscous"]) < 2.0
    assert max(abs(e) for e in err["coulomb"]) < 2.0


# -- the faithful law on what the identification found (issue 4 with issue 3 landed) ------


def test_faithful_law_on_the_identified_mk3s_meets_the_paper_cases_at_cf_one(mk3s_ident):
    robot, ident = mk3s_ident
    result = run_demo(robot, law="faithful", estimates=ident.estimates())
    by_case = {(c.cf, c.cd, c.cg): c for c in result.cases}
    for case in ((1.0, 0.0, 0.0), (1.0, 0.5, 0.0)):
        assert by_case[case].stable and by_case[case].nrmse <= 0.05, case
    # cf = 0.5 cannot be faithful without a model (docs/faithful.md): stable, nrmse 0.34
    light = by_case[(0.5, 0.0, 0.0)]
    assert light.stable and light.nrmse < 0.5


def test_faithful_law_on_the_identified_kr6_meets_the_paper_cases_at_cf_one(kr6_ident):
    robot, ident = kr6_ident
    cases = ((1.0, 0.0, 0.0), (1.0, 0.5, 0.0))
    result = run_demo(robot, law="faithful", estimates=ident.estimates(), cases=cases)
    for c in result.cases:
        assert c.stable and c.nrmse <= 0.05, (c.cf, c.cd, c.nrmse)


# -- gravity on an arm whose joints stick ----------------------------------------------------


def _gravity_errors(robot, sweep_rad):
    """Worst |reading - true gravity| [N·m], averaged per posture, over three postures of
    the sticking MK3S (its monitor noisy, as ``typical`` has it)."""
    from ffn.ident import IdentifyConfig
    from ffn.ident.procedure import _Experiment
    from ffn.sim.profiles import build_arm, profile, profile_estimates

    prof = profile("typical", 0)  # LuGre friction, static friction 1.3 Coulomb
    exp = _Experiment(
        robot, build_arm(robot, prof), IdentifyConfig(gravity_sweep_rad=sweep_rad), None
    )
    truth = profile_estimates(robot, prof).gravity
    worst = 0.0
    for offset in ((0.5, -0.4), (-0.3, 0.6), (0.9, 0.2)):
        readings = exp.gravity_readings(robot.home + np.array(offset), 2.0)
        error = np.mean([y - truth.torque(q) for q, y in readings], axis=0)  # noise averaged
        worst = max(worst, float(np.abs(error).max()))
    return worst


def test_gravity_swept_through_a_posture_is_free_of_the_friction_a_hold_keeps(mk3s):
    """Held, a sticking joint reads gravity plus what its friction kept (measured 1.13 N·m
    at worst; its static friction is 1.35); swept up and back at 0.1 rad/s, the paired
    readings are gravity to 0.013 N·m."""
    assert _gravity_errors(mk3s, 0.0) > 0.5
    assert _gravity_errors(mk3s, 0.06) < 0.04


def test_a_line_move_cruises_every_joint_together(kr6):
    from ffn.ident.motion import Driver
    from ffn.sim import SimulatedArm

    drv = Driver(SimulatedArm(kr6), kr6.lower_limits, kr6.upper_limits)
    start = drv.qd.copy()
    delta = np.linspace(-0.05, 0.1, kr6.nq)
    rec = drv.line(start + delta, 0.1, 0.15)
    share = (rec.qd - start) / delta
    np.testing.assert_allclose(share, share[:, :1] * np.ones(kr6.nq), atol=1e-12)  # one line
    np.testing.assert_allclose(rec.qd[-1], start + delta, atol=1e-15)
    speed = np.abs(np.diff(rec.qd[:, -1])) / drv.period_s  # the furthest joint
    assert speed.max() == pytest.approx(0.1, rel=2e-2)
    with pytest.raises(ParameterError, match="away from the reference"):
        drv.line(drv.qd, 0.1, 0.15)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gravity_sweep_rad", -0.01),
        ("gravity_sweep_rad", float("nan")),
        ("gravity_sweep_speed", 0.0),
    ],
)
def test_a_gravity_sweep_out_of_range_is_refused(field, value):
    from ffn.ident import IdentifyConfig

    with pytest.raises(ParameterError, match=field):
        IdentifyConfig(**{field: value})
