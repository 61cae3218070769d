"""nrmse and tip error on hand-made trajectories."""

import math

import numpy as np
import pytest

import ffn
from ffn.metrics import (
    STILL_JOINT_FRACTION,
    joint_nrmse,
    loaded_nrmse,
    max_tip_error_mm,
    nrmse,
    peak_push_torque,
    peak_tip_displacement_mm,
)
from ffn.records import Trajectory, Trip


def _traj(q, tip=None, stable=True, force=None):
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    tip = np.zeros((n, 3)) if tip is None else np.asarray(tip, dtype=float)
    return Trajectory(
        t=np.arange(n) * 1e-3,
        q=q,
        dq=np.zeros_like(q),
        qd=q,
        tau_monitor=np.zeros_like(q),
        force=np.zeros((n, 3)) if force is None else np.asarray(force, dtype=float),
        tip=tip,
        trip=None if stable else Trip(0.001, "test"),
    )


def test_nrmse_is_the_worst_joints_relative_rms_error():
    ideal = _traj([[0, 0], [1, 2], [2, 4]])
    real = _traj([[0, 0], [1.1, 2], [2.2, 4.4]])
    ref = np.sqrt(np.mean(np.array([[0, 0], [1, 2], [2, 4]]) ** 2, axis=0))
    err = np.sqrt(np.mean(np.array([[0, 0], [0.1, 0], [0.2, 0.4]]) ** 2, axis=0))
    assert nrmse(real, ideal) == pytest.approx(np.max(err / ref))


def test_a_joint_eq6_barely_moves_is_left_out():
    still = 0.5 * STILL_JOINT_FRACTION
    ideal = _traj([[0, 0], [1, still], [2, 2 * still]])
    real = _traj([[0, 0], [1, 0.0], [2, 0.0]])  # joint 2 "error" is 100 % of a tiny travel
    assert nrmse(real, ideal) == 0.0


def test_a_tripped_run_has_no_fidelity():
    ideal = _traj([[0.0], [1.0]])
    real = _traj([[0.0], [1.0]], stable=False)
    assert math.isinf(nrmse(real, ideal)) and math.isinf(max_tip_error_mm(real, ideal))


def test_tip_measures_are_in_millimetres():
    tip = [[0, 0, 0], [0.003, 0.004, 0]]
    real, ideal = _traj([[0.0], [1.0]], tip=tip), _traj([[0.0], [1.0]])
    assert max_tip_error_mm(real, ideal) == pytest.approx(5.0)
    assert peak_tip_displacement_mm(real) == pytest.approx(5.0)


def test_joint_nrmse_is_per_joint_and_nan_on_still_joints():
    still = 0.5 * STILL_JOINT_FRACTION
    ideal = _traj([[0, 0, 0], [1, 2, still], [2, 4, 2 * still]])
    real = _traj([[0, 0, 0], [1.1, 2, 0], [2.2, 4.4, 0]])
    per = joint_nrmse(real, ideal)
    assert np.isnan(per[2]) and np.nanmax(per) == nrmse(real, ideal)
    assert per[0] == pytest.approx(0.1)
    assert per[1] == pytest.approx(np.sqrt(0.16 / 3) / np.sqrt(20 / 3))
    assert np.isnan(joint_nrmse(real, _traj(np.zeros((3, 3))))).all()


@pytest.mark.parametrize("name", ["mk3s", "kr6r900"])
def test_push_torque_is_the_tip_force_through_the_finite_difference_jacobian(name):
    robot = ffn.load_robot(name)
    rng = np.random.default_rng(3)
    q = robot.home + rng.uniform(-0.3, 0.3, (4, robot.nq))
    f = rng.normal(0.0, 20.0, (4, 3))
    h, expected = 1e-6, np.zeros(robot.nq)
    for qk, fk in zip(q, f, strict=True):  # tau = (dp/dq)^T f, p the tip position
        jac = np.empty((3, robot.nq))
        for j in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[j] = h
            jac[:, j] = (robot.frame_position(qk + dq) - robot.frame_position(qk - dq)) / (2 * h)
        expected = np.maximum(expected, np.abs(jac.T @ fk))
    got = peak_push_torque(robot, _traj(q, force=f))
    assert got == pytest.approx(expected, rel=1e-7, abs=1e-8)


def test_loaded_nrmse_leaves_out_the_joints_the_push_loads_below_their_coulomb_friction():
    robot = ffn.load_robot("mk3s")
    q = np.outer(np.linspace(0.0, 1.0, 5), [0.2, 0.1]) + robot.home
    tau = peak_push_torque(robot, _traj(q, force=np.tile([-100.0, 0, 0], (5, 1))))
    assert (tau > robot.friction.coulomb).all()  # the demo's push loads both joints
    real = _traj(q + np.outer(np.linspace(0.0, 1.0, 5), [0.01, 0.05]))
    pushed = _traj(q, force=np.tile([-100.0, 0, 0], (5, 1)))
    value, loaded = loaded_nrmse(robot, real, pushed)
    assert loaded.all() and value == pytest.approx(nrmse(real, pushed))
    light = _traj(q, force=np.tile([-1e-6, 0, 0], (5, 1)))
    value, loaded = loaded_nrmse(robot, real, light)
    assert value is None and not loaded.any()
