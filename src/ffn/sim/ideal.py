"""The ideal reference: eq. (6) integrated directly, the target of every fidelity measure.

H(q) qdd + h(q, dq) = (1/cf) tau_f - cd tau_d - cg tau_g

with the arm's true H (armature included), h, friction tau_d and gravity tau_g = g(q) + b.
ABA on a copy of the model without gravity gives qdd = H^-1 (rhs - h). Integrated with the
plant's semi-implicit Euler at the same step and under the same force samples, so that the
realised and ideal motions differ only through the controller and servo.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffn.robot import Robot
from ffn.sim.plant import Plant

__all__ = ["IdealArm"]


class IdealArm:
    """An arm that obeys eq. (6) exactly, for coefficients (cf, cd, cg)."""

    def __init__(self, robot: Robot, cf: float, cd: float, cg: float) -> None:
        self.robot = robot
        self.cf, self.cd, self.cg = cf, cd, cg
        self.truth = Plant(robot)  # for the true gravity, friction and Jacobians
        self.model0 = pin.Model(robot.model)
        self.model0.gravity = pin.Motion.Zero()
        self.data0 = self.model0.createData()
        self.q = np.array(robot.home, dtype=float)
        self.v = np.zeros(robot.nq)

    def reset(self, q: np.ndarray) -> None:
        """Start at rest at posture ``q``."""
        self.q = np.array(q, dtype=float)
        self.v = np.zeros(self.robot.nq)
        self.truth.reset(self.q)

    def external_torque(self, force_world: np.ndarray, frame_id: int) -> np.ndarray:
        """J(q)^T f at the ideal arm's posture."""
        self.truth.q = self.q
        return self.truth.external_torque(force_world, frame_id)

    def step(self, tau_f: np.ndarray | None, dt: float) -> None:
        """Advance eq. (6) by ``dt`` [s] under the external joint torque ``tau_f`` [N·m]."""
        rhs = np.zeros(self.robot.nq) if tau_f is None else tau_f / self.cf
        if self.cd != 0.0:
            rhs = rhs - self.cd * self.truth.friction.torque(self.v)
        if self.cg != 0.0:
            rhs = rhs - self.cg * self.truth.gravity(self.q)
        acc = pin.aba(self.model0, self.data0, self.q, self.v, rhs)
        self.v = self.v + dt * acc
        self.q = self.q + dt * self.v
