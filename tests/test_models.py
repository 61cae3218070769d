"""Friction, servo and gravity models against independent math."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ffn
from ffn.errors import ParameterError
from ffn.models import (
    FrictionModel,
    GravityModel,
    GravityRegressor,
    GravityTransient,
    ServoGains,
    integral_time_for_time_constant,
    slow_time_constant,
)
from ffn.sim import dynamic_parameters


def test_friction_is_viscous_plus_coulomb():
    f = FrictionModel.create([2.0, 0.5], [1.0, 0.2], 2, sign_band=0.0)
    np.testing.assert_allclose(f.torque(np.array([0.3, -2.0])), [2 * 0.3 + 1, 0.5 * -2 - 0.2])
    smooth = FrictionModel.create([0.0, 0.0], [1.0, 1.0], 2, sign_band=0.01)
    tau = smooth.torque(np.array([1.0, -1e-4]))
    assert tau[0] == pytest.approx(1.0)
    assert tau[1] == pytest.approx(np.tanh(-0.01))


def test_friction_rejects_negative_and_wrong_length():
    with pytest.raises(ParameterError, match=r"viscous friction D must be >= 0.*-1.0"):
        FrictionModel.create([-1.0, 0.0], [0.0, 0.0], 2)
    with pytest.raises(ParameterError, match=r"Coulomb friction mu must have length 2.*\(3,\)"):
        FrictionModel.create([0.0, 0.0], [0.0, 0.0, 0.0], 2)


def test_servo_gains_validation_names_the_value():
    with pytest.raises(ParameterError, match=r"Kv must be > 0.*0.0"):
        ServoGains.create(25, 0.0, 1.0, 0.5, 1.0, 2)
    with pytest.raises(ParameterError, match="Ktau must be finite"):
        ServoGains.create(25, 150, [1.0, np.nan], 0.5, 1.0, 2)


@given(
    kp=st.floats(5, 60),
    kv_over_kp=st.floats(4.0, 16.0),
    ratio=st.floats(3.0, 100.0),
    damping=st.floats(0.0, 20.0),
)
@settings(max_examples=60, deadline=None)
def test_integral_time_gives_the_requested_slow_time_constant(kp, kv_over_kp, ratio, damping):
    # a cascade tuned the usual way: the velocity loop at least 4x faster than the position
    # loop, the integrator the slow mode well below both
    kv, t = kv_over_kp * kp, ratio / kp
    ti = integral_time_for_time_constant(kp, kv, t, damping)
    assert slow_time_constant(kp, kv, ti, damping) == pytest.approx(t, rel=1e-7)


def test_integral_time_rejects_a_time_constant_faster_than_the_position_loop():
    with pytest.raises(ParameterError, match="T must exceed 1/Kp"):
        integral_time_for_time_constant(25.0, 150.0, 0.01)


def test_mk3s_integral_times_give_the_papers_time_constants(mk3s):
    damping = mk3s.friction.slope_at_rest / mk3s.servo.ktau
    s = mk3s.servo
    np.testing.assert_allclose(slow_time_constant(s.kp, s.kv, s.ti, damping), [0.6, 0.5])
    np.testing.assert_allclose(mk3s.gravity_time_constants, [0.6, 0.5], rtol=1e-9)


def test_mk3s_coupled_linear_loop_has_the_papers_time_constants(mk3s):
    """Independent check: eigenvalues of the whole linearised arm (H, gravity, friction)."""
    model, data, q, n = mk3s.model, mk3s.model.createData(), mk3s.home, 2
    h = pin.crba(model, data, q)
    h = np.triu(h) + np.triu(h, 1).T
    eps = 1e-6
    g = np.column_stack(
        [
            (
                pin.computeGeneralizedGravity(model, data, q + eps * e)
                - pin.computeGeneralizedGravity(model, data, q - eps * e)
            )
            / (2 * eps)
            for e in np.eye(n)
        ]
    )
    s = mk3s.servo
    k, kp, inv_ti = np.diag(s.ktau * s.kv), np.diag(s.kp), np.diag(1 / s.ti)
    b = np.diag(mk3s.friction.slope_at_rest)
    hi, z, i = np.linalg.inv(h), np.zeros((n, n)), np.eye(n)
    a = np.block(
        [[z, i, z], [hi @ (-k @ kp - g), hi @ (-k - b), hi @ k], [-inv_ti @ kp, -inv_ti, z]]
    )
    slow = sorted(-1.0 / np.linalg.eigvals(a).real)[-2:]
    np.testing.assert_allclose(slow, [0.5, 0.6], rtol=3e-3)


@pytest.mark.parametrize("name", ffn.registry_names())
def test_base_gravity_regressor_reproduces_pinocchio_gravity(name):
    robot = ffn.load_robot(name)
    reg = GravityRegressor.from_model(robot.model)
    a = reg.base_parameters(dynamic_parameters(robot))
    model = GravityModel.create(reg, a, np.zeros(robot.nq))
    data = robot.model.createData()
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        np.testing.assert_allclose(
            model.torque(q), pin.computeGeneralizedGravity(robot.model, data, q), atol=1e-10
        )
        np.testing.assert_allclose(reg(q) @ a, model.torque(q), atol=1e-10)
    # full column rank over the sampled postures
    stacked = np.vstack([reg(rng.uniform(-np.pi, np.pi, robot.nq)) for _ in range(30)])
    assert np.linalg.matrix_rank(stacked) == reg.n_base


def _scrambled(robot, seed):
    model = pin.Model(robot.model)
    rng = np.random.default_rng(seed)
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia(
            rng.uniform(0.5, 5.0), rng.uniform(-0.2, 0.2, 3), np.diag(rng.uniform(0.01, 0.1, 3))
        )
    return model


@pytest.mark.parametrize("name", ["mk3s", "kr6r900"])
def test_gravity_regressor_does_not_depend_on_inertias(name):
    robot = ffn.load_robot(name)
    reg = robot.gravity_regressor()
    reg_scrambled = GravityRegressor.from_model(
        _scrambled(robot, 3), assume_zero=robot.gravity_assume_zero
    )
    assert reg.names == reg_scrambled.names
    np.testing.assert_array_equal(reg.combination, reg_scrambled.combination)
    q = np.random.default_rng(4).uniform(-1, 1, robot.nq)
    np.testing.assert_array_equal(reg(q), reg_scrambled(q))


def test_mk3s_regressor_is_the_papers_c_of_q(mk3s):
    """Section 2.4: C(q) = [[cos q1, cos(q1+q2)], [0, cos(q1+q2)]], a in the paper's form."""
    reg = mk3s.gravity_regressor()
    assert reg.names == ("m*cx[joint1]", "m*cx[joint2]")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-2, 2, 2)
        c1, c12 = np.cos(q[0]), np.cos(q.sum())
        np.testing.assert_allclose(reg(q), [[c1, c12], [0.0, c12]], atol=1e-12)
    # a from the URDF's masses and lengths (lc1 from docs/units.md), in monitor units
    a = reg.base_parameters(dynamic_parameters(mk3s)) / mk3s.servo.monitor_scale
    np.testing.assert_allclose(a, [0.114, 0.041], rtol=1e-4)


def test_mk3s_unrestricted_regressor_adds_the_sine_columns(mk3s):
    reg = GravityRegressor.from_model(mk3s.model)
    assert reg.n_base == 4
    q = np.array([0.3, 0.5])
    np.testing.assert_allclose(reg(q)[:, [1, 3]], [[-np.sin(0.3), -np.sin(0.8)], [0, -np.sin(0.8)]])


def test_assume_zero_names_must_be_base_parameters(mk3s):
    with pytest.raises(ParameterError, match=r"m\*cq\[joint1\].*known: m\*cx\[joint1\]"):
        GravityRegressor.from_model(mk3s.model, assume_zero=("m*cq[joint1]",))


def test_gravity_transient_is_a_first_order_lag_with_time_constant_T():
    period = 1e-3
    lag = GravityTransient([0.6, 0.5], period, 2)
    lag.reset(np.zeros(2))
    g = np.array([1.0, 2.0])
    out = [lag.update(g).copy() for _ in range(1000)]
    t = period * np.arange(1, 1001)
    expected = np.outer(1 - np.exp(-t / 0.6), [1.0, 0.0]) + np.outer(1 - np.exp(-t / 0.5), [0, 2.0])
    np.testing.assert_allclose(np.array(out), expected, rtol=1e-10)


def test_gravity_transient_starts_settled_when_not_reset_to_a_value():
    lag = GravityTransient([0.6], 1e-3, 1)
    np.testing.assert_array_equal(lag.update(np.array([3.0])), [3.0])
