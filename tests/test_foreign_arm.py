"""Identification and the default law on an arm written here, not the project's simulated arm.

Issue 11 asks that an identification run on a RobotInterface of a test file feeds
``from_identification`` and that the law then follows eq. (6) on it. :class:`ForeignArm` is
written from the paper alone (eq. (1) for the plant, Fig. 1 for the servo, a torque monitor
averaged over the controller period) and differs from ffn.sim where a real arm would:

- the plant is integrated by classic Runge-Kutta (4th order) over each servo period, not by
  the simulator's semi-implicit Euler;
- the servo's velocity loop reads the plant's true velocity, not a backward difference;
- its friction is not the robot file's: viscous 10 % above it, Coulomb 10 % below, and a
  Coulomb sign band of 0.002 rad/s against the estimate's 0.01 (chosen: off the values that
  the law's model starts from, within what section 2.4's identification is there to find);
- the state at start is the servo's settled hold at home, computed here from Pinocchio's
  gravity and the arm's own offset.

Nothing of ffn.sim is used to build or run it; eq. (6) (ffn.sim.run_ideal) is only the yardstick.
"""

import numpy as np
import pinocchio as pin
import pytest

from ffn.control import from_identification
from ffn.demo import DEMO_DURATION_S, demo_push
from ffn.ident import identify
from ffn.interface import RobotInterface
from ffn.metrics import nrmse
from ffn.models import FrictionModel
from ffn.runtime import run
from ffn.sim import StaticFriction, run_ideal

CONTROLLER_PERIOD_S = 1e-3  # section 3.1's 1 ms
SERVO_STEPS = 4  # 0.25 ms servo period (the project's documented servo rate, docs/servo.md)
SIGN_BAND_RAD_S = 0.002


class ForeignArm:
    """A two-loop P-PI arm of eq. (1) and Fig. 1, written independently of ffn.sim."""

    def __init__(self, robot, force=None):
        self.model, self.data = robot.model, robot.model.createData()
        self.gains, self.force = robot.servo, force
        self.frame = robot.tip_frame_id
        self.viscous = 1.1 * robot.friction.viscous
        self.coulomb = 0.9 * robot.friction.coulomb
        self.offset = np.array(robot.offset, dtype=float)
        self.q, self.dq = np.array(robot.home, dtype=float), np.zeros(robot.nq)
        hold = pin.computeGeneralizedGravity(self.model, self.data, self.q) + self.offset
        self.z = hold / (self.gains.ktau * self.gains.kv)  # the integrator holding the arm
        self.qd, self.t = self.q.copy(), 0.0
        self.reading = hold / self.gains.monitor_scale

    @property
    def period_s(self):
        return CONTROLLER_PERIOD_S

    def read_state(self):
        return self.q.copy(), self.dq.copy()

    def read_torque_monitor(self):
        return self.reading.copy()

    def write_reference(self, qd):
        self.qd = np.array(qd, dtype=float)

    def _acceleration(self, q, dq, tau, t):
        """Eq. (1) solved for the acceleration, the external force at the tip included."""
        rhs = tau - self.viscous * dq - self.coulomb * np.tanh(dq / SIGN_BAND_RAD_S)
        rhs = rhs - self.offset
        if self.force is not None:
            pin.forwardKinematics(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            jac = pin.computeFrameJacobian(
                self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED
            )
            f = self.force.force(t, np.zeros(3), np.zeros(3))  # a push reads no state
            rhs = rhs + jac[:3].T @ f
        return pin.aba(self.model, self.data, q, dq, rhs)

    def wait(self):
        g, h = self.gains, CONTROLLER_PERIOD_S / SERVO_STEPS
        total = np.zeros_like(self.q)
        for _ in range(SERVO_STEPS):
            e_v = g.kp * (self.qd - self.q) - self.dq
            tau = g.ktau * g.kv * (e_v + self.z)
            self.z = self.z + e_v * h / g.ti
            total += tau
            q, v, t = self.q, self.dq, self.t  # RK4 with the torque held over the step
            a1 = self._acceleration(q, v, tau, t)
            v2, q2 = v + 0.5 * h * a1, q + 0.5 * h * v
            a2 = self._acceleration(q2, v2, tau, t + 0.5 * h)
            v3, q3 = v + 0.5 * h * a2, q + 0.5 * h * v2
            a3 = self._acceleration(q3, v3, tau, t + 0.5 * h)
            v4, q4 = v + h * a3, q + h * v3
            a4 = self._acceleration(q4, v4, tau, t + h)
            self.q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            self.dq = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            self.t += h
        self.reading = total / SERVO_STEPS / g.monitor_scale  # the period's mean


def test_the_foreign_arm_is_a_robot_interface(mk3s):
    arm = ForeignArm(mk3s)
    assert isinstance(arm, RobotInterface)
    q0, _ = arm.read_state()
    for _ in range(200):  # settled: holding its reference, it stays where it is
        arm.write_reference(q0)
        arm.wait()
    q, dq = arm.read_state()
    assert np.abs(q - q0).max() < 1e-9 and np.abs(dq).max() < 1e-7


@pytest.fixture(scope="module")
def foreign_identification(mk3s):
    return identify(mk3s, ForeignArm(mk3s))


def test_identification_finds_the_foreign_arm_s_friction(foreign_identification, mk3s):
    friction = foreign_identification.estimates().friction
    np.testing.assert_allclose(friction.viscous, 1.1 * mk3s.friction.viscous, rtol=0.03)
    np.testing.assert_allclose(friction.coulomb, 0.9 * mk3s.friction.coulomb, rtol=0.15)


@pytest.mark.parametrize("cd", [0.0, 0.5])
def test_the_identified_law_follows_eq6_on_the_foreign_arm(foreign_identification, mk3s, cd):
    """Identified on the foreign arm alone, the default law follows eq. (6) there at cf = 1.

    Measured (nrmse, (1, 0, 0) / (1, 0.5, 0)): 0.046 / 0.042 identified, the same with the
    arm's exact friction, and 0.013 / 0.009 when its sign band is the estimate's 0.01 rad/s:
    the sharper Coulomb transition costs 0.03. Before commissioning tried a period mean over
    the velocities at the servo's samples (this arm's servo reads the true velocity) they
    were 0.054 / 0.057, over issue 11's 0.05. The bound here is 0.1, a seventh of the
    literal law's 0.7 and a quarter of an unmodelled one-period delay's 0.40
    (docs/robustness.md), where an identification that missed the servo or the friction
    lands.
    """
    push = demo_push(mk3s)
    law = from_identification(foreign_identification, cf=1.0, cd=cd, cg=0.0)
    traj = run(ForeignArm(mk3s, force=push), law, duration_s=DEMO_DURATION_S, kinematics=mk3s)
    assert traj.stable
    arm = ForeignArm(mk3s)
    truth = FrictionModel.create(arm.viscous, arm.coulomb, mk3s.nq, SIGN_BAND_RAD_S)
    ideal = run_ideal(
        mk3s,
        cf=1.0,
        cd=cd,
        cg=0.0,
        duration_s=DEMO_DURATION_S,
        force=push,
        friction=StaticFriction(truth),
    )
    assert nrmse(traj, ideal) < 0.1
