"""The forcefree law with independent compensation, eq. (7), (9), (3), (10)-(11).

It sees what an industrial controller sees: q, dq, the torque monitor, the servo gains, its
own past commands, and the friction and gravity estimates. It never reads a mass or an
inertia: gravity comes from the kinematic regressor C(q) and the coefficients a, b.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ffn._validate import scalar
from ffn.control.faithful import FAITHFUL_LAWS, FaithfulLaw
from ffn.errors import ConfigurationError, ParameterError
from ffn.interface import DEFAULT_MONITOR_SAMPLING
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel, GravityTransient
from ffn.models.servo import ServoGains

__all__ = [
    "DEFAULT_LAW",
    "DEFAULT_SERVO_PERIOD_S",
    "LAWS",
    "MODEL_BASED_LAWS",
    "ORACLE_LAWS",
    "ForceFreeController",
]

#: The laws this controller implements, with one line each.
LAWS: dict[str, str] = {
    "paper": "eq. (7) with the external torque of eq. (9), literally as in the paper",
    "paper-eq8": (
        "eq. (7) with the exact external torque of eq. (8) from the simulator "
        "(an oracle: not realisable on a real arm, for checking the law's algebra)"
    ),
    **FAITHFUL_LAWS,
}

#: Laws that need the robot's Pinocchio model (``model=``): model-based, for comparison only.
MODEL_BASED_LAWS = frozenset({"faithful-model"})
#: Laws that need the simulator's exact external torque (``external_torque=``): oracles.
ORACLE_LAWS = frozenset({"paper-eq8"})

#: Servo period [s]: 0.25 ms, the usual current/velocity loop rate of an industrial drive
#: (shared/DESIGN.md, "about 0.25 ms"); the faithful laws assume it when none is given, and
#: the simulator runs its servo at it by default (ffn.sim.loop).
DEFAULT_SERVO_PERIOD_S = 2.5e-4


#: The law used when none is named: the best model-free one measured so far.
DEFAULT_LAW = "faithful"


class ForceFreeController:
    """Forcefree control with independent compensation (section 2.3 of the paper).

    Args:
        servo: the servo's gains Kp, Kv, Ktau and its monitor unit.
        friction: the friction estimate of eq. (3) [SI].
        gravity: the gravity estimate of eq. (10), with the T of eq. (11) [SI].
        cf: inertia coefficient of eq. (6), > 0.
        cd: friction coefficient of eq. (6), >= 0.
        cg: gravity coefficient of eq. (6), >= 0.
        period_s: controller period [s].
        law: a name from :data:`LAWS`.
        external_torque: for ``law="paper-eq8"`` only, a callable returning the exact
            external joint torque [N·m] now (the simulator's eq. (8)).
        servo_period_s: the servo's own period [s], used by the faithful laws (which
            predict the servo over a held period).
        model: for the model-based laws (:data:`MODEL_BASED_LAWS`) only, the robot's
            Pinocchio model.
        monitor_sampling: for the faithful laws, what a monitor reading holds: ``"mean"``
            (the servo torque over the last period) or ``"last"`` (its last servo sample).

    """

    def __init__(
        self,
        servo: ServoGains,
        friction: FrictionModel,
        gravity: GravityModel,
        *,
        cf: float,
        cd: float,
        cg: float,
        period_s: float = 1e-3,
        law: str = DEFAULT_LAW,
        external_torque: Callable[[], np.ndarray] | None = None,
        servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
        model: pin.Model | None = None,
        monitor_sampling: str = DEFAULT_MONITOR_SAMPLING,
    ) -> None:
        self.cf = scalar("cf", cf, positive=True)
        self.cd = scalar("cd", cd, nonnegative=True)
        self.cg = scalar("cg", cg, nonnegative=True)
        self.period_s = scalar("period_s", period_s, positive=True)
        if law not in LAWS:
            raise ParameterError(f"unknown law {law!r}; known: {', '.join(LAWS)}")
        n = servo.n
        for what, m in (("friction", friction.n), ("gravity", gravity.regressor.nq)):
            if m != n:
                raise ParameterError(f"{what} estimate has {m} joints, the servo has {n}")
        if law in ORACLE_LAWS and external_torque is None:
            raise ConfigurationError(f"law {law!r} needs external_torque (a simulator oracle)")
        if law in MODEL_BASED_LAWS and model is None:
            raise ConfigurationError(f"law {law!r} needs model= (the robot's Pinocchio model)")
        self.law = law
        self.n = n
        self._faithful = (
            FaithfulLaw(
                servo,
                friction,
                gravity,
                cf=self.cf,
                cd=self.cd,
                cg=self.cg,
                period_s=self.period_s,
                servo_period_s=servo_period_s,
                model=model if law in MODEL_BASED_LAWS else None,
                monitor_sampling=monitor_sampling,
            )
            if law in FAITHFUL_LAWS
            else None
        )
        self.servo = servo
        self.friction = friction
        self.gravity = gravity
        self._external_torque = external_torque
        tc = gravity.time_constants
        self._transient = None if tc is None else GravityTransient(tc, self.period_s, n)
        # eq. (7) as qd = q + inv_kp * (dq + inv_kvkt * u)
        self._inv_kp = 1.0 / servo.kp
        self._inv_kvkt = 1.0 / (servo.kv * servo.ktau)
        # qd = q + dq / Kp + k_monitor tau_monitor + k_friction tau_d + k_gravity tau_g
        gain = self._inv_kp * self._inv_kvkt
        self._k_monitor = -gain * servo.monitor_scale / self.cf
        self._k_friction = gain * (1.0 / self.cf - self.cd)
        self._k_gravity = gain * (1.0 / self.cf - self.cg)
        self._shape = (n,)

    def reset(self) -> None:
        """Forget the state (the gravity transient restarts settled at the next posture)."""
        if self._transient is not None:
            self._transient.reset()
        if self._faithful is not None:
            self._faithful.reset()

    def step(self, q: npt.ArrayLike, dq: npt.ArrayLike, tau_monitor: npt.ArrayLike) -> np.ndarray:
        """One controller period: the position reference qd [rad] from the measurements.

        Args:
            q: joint positions [rad].
            dq: joint velocities [rad/s].
            tau_monitor: the servo's torque monitor [monitor unit].

        """
        q = self._check("q", q)
        dq = self._check("dq", dq)
        tau_monitor = self._check("tau_monitor", tau_monitor)
        if self._faithful is not None:
            try:
                return self._faithful.step(q, dq, self.servo.monitor_scale * tau_monitor)
            except ParameterError:
                self._raise_non_finite(q, dq, tau_monitor)
                raise
        tau_d = self.friction.torque(dq)  # eq. (3)
        g = self.gravity.torque(q)  # eq. (10)
        tau_g = g if self._transient is None else self._transient.update(g)  # eq. (11)
        if self._external_torque is None:
            # eq. (9) put into (7): u = (1/cf) tau_f - cd tau_d - cg tau_g with
            # tau_f = -(tau_s - tau_d - tau_g) and tau_s = scale x monitor, folded into
            # per-joint gains computed once (the same arithmetic, fewer array operations).
            qd = q + self._inv_kp * dq
            qd += self._k_monitor * tau_monitor
            qd += self._k_friction * tau_d
            qd += self._k_gravity * tau_g
        else:
            tau_f = self._external_torque()  # eq. (8), exact
            u = tau_f / self.cf - self.cd * tau_d - self.cg * tau_g
            qd = q + self._inv_kp * (dq + self._inv_kvkt * u)  # eq. (7)
        if not math.isfinite(qd.dot(qd)):  # one cheap test: a NaN or inf anywhere shows here
            self._raise_non_finite(q, dq, tau_monitor)
        return qd

    def _raise_non_finite(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> None:
        for name, value in (("q", q), ("dq", dq), ("tau_monitor", tau_monitor)):
            if not np.isfinite(value).all():
                raise ParameterError(f"{name} must be finite, got {value.tolist()}")
        raise ParameterError("the command is not finite (an estimate returned a non-finite torque)")

    def _check(self, name: str, value: npt.ArrayLike) -> np.ndarray:
        if type(value) is np.ndarray and value.shape == self._shape and value.dtype == float:
            return value  # the fast path of every closed-loop step
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.n,):
            raise ParameterError(f"{name} must have length {self.n}, got shape {arr.shape}")
        return arr
