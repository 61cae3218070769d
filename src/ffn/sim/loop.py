"""The closed loop: a simulated arm behind RobotInterface, a law on top, and the ideal twin."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ffn._validate import scalar
from ffn.control.forcefree import (
    DEFAULT_LAW,
    DEFAULT_SERVO_PERIOD_S,
    MODEL_BASED_LAWS,
    ORACLE_LAWS,
    ForceFreeController,
)
from ffn.errors import ParameterError
from ffn.interface import DEFAULT_MONITOR_SAMPLING, check_monitor_sampling
from ffn.robot import Robot
from ffn.sim.forces import Push
from ffn.sim.ideal import IdealArm
from ffn.sim.monitor import TorqueMonitor
from ffn.sim.plant import Plant
from ffn.sim.servo import SERVOS, IdealServo, PPIServo
from ffn.sim.truth import Estimates, true_estimates

__all__ = [
    "DEFAULT_CONTROLLER_PERIOD_S",
    "DEFAULT_SERVO_PERIOD_S",
    "MAX_FOLLOWING_ERROR_RAD",
    "SimulatedArm",
    "Trajectory",
    "make_controller",
    "run_forcefree",
    "run_ideal",
]

#: Controller period [s]: 1 ms, the fastest reference update industrial controllers expose
#: (shared/DESIGN.md, 1-4 ms).
DEFAULT_CONTROLLER_PERIOD_S = 1e-3
#: Following-error trip [rad]: an industrial controller stops the arm when |qd - q| exceeds
#: a limit. Chosen: 0.5 rad, far above any faithful forcefree motion (the law's qd - q is
#: of order 0.01 rad) and reached within a few periods by a diverging loop.
MAX_FOLLOWING_ERROR_RAD = 0.5


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of one run at the controller period.

    Attributes:
        t: time [s], shape (N,).
        q: joint positions [rad], (N, n).
        dq: joint velocities [rad/s], (N, n).
        qd: position references written [rad], (N, n) (the ideal twin: equal to q).
        tau_monitor: torque monitor readings [monitor unit], (N, n) (ideal twin: zeros).
        force: external force [N], world frame, (N, 3).
        tip: tip position [m], world frame, (N, 3).
        stable: False when the run tripped (non-finite state, reference outside the joint
            range, or following error above the trip).
        trip_time_s: when it tripped [s], or None.
        trip_reason: why it tripped, or "".

    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    tau_monitor: np.ndarray
    force: np.ndarray
    tip: np.ndarray
    stable: bool = True
    trip_time_s: float | None = None
    trip_reason: str = ""


class SimulatedArm:
    """A simulated industrial arm: plant, servo and torque monitor, as a RobotInterface.

    Args:
        robot: the arm.
        servo: ``"ppi"`` (Fig. 1) or ``"ideal"`` (eq. (2)-(5)).
        force: the external push, or None.
        controller_period_s: how often a reference is taken [s].
        servo_period_s: the servo and integration period [s].
        monitor_noise: standard deviation of the monitor noise [monitor unit].
        monitor_filter_s: first-order filter time constant on the monitor [s].
        seed: noise seed.
        monitor_sampling: what one monitor reading holds: ``"mean"``, the servo torque
            averaged over the controller period (the default: a drive reports the torque it
            applied since the last read), or ``"last"``, the torque of the period's last
            servo step (an instantaneous sample of the P part's sawtooth while the held
            reference lags a moving arm: it reads low by Ktau Kv Kp v x 1.5 servo periods,
            which an identification would take for less viscous friction).

    """

    def __init__(
        self,
        robot: Robot,
        *,
        servo: str = "ppi",
        force: Push | None = None,
        controller_period_s: float = DEFAULT_CONTROLLER_PERIOD_S,
        servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
        monitor_noise: float = 0.0,
        monitor_filter_s: float = 0.0,
        seed: int = 0,
        monitor_sampling: str = DEFAULT_MONITOR_SAMPLING,
    ) -> None:
        if servo not in SERVOS:
            raise ParameterError(f"unknown servo {servo!r}; known: {', '.join(sorted(SERVOS))}")
        tc = scalar("controller_period_s", controller_period_s, positive=True)
        ts = scalar("servo_period_s", servo_period_s, positive=True)
        ratio = tc / ts
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"controller period {tc} s must be a whole multiple of the servo period {ts} s"
            )
        self._mean_monitor = check_monitor_sampling(monitor_sampling) == "mean"
        self.robot = robot
        self._period = tc
        self.servo_period_s = ts
        self._substeps = round(ratio)
        self.plant = Plant(robot)
        self.servo: PPIServo | IdealServo = (
            PPIServo(robot.servo, ts) if servo == "ppi" else IdealServo(robot.servo, self.plant)
        )
        self.monitor = TorqueMonitor(
            robot.servo.monitor_scale, monitor_noise, monitor_filter_s, tc, seed
        )
        self.force = force
        self._frame_id = _force_frame_id(robot, force)
        self.reset(robot.home)

    @property
    def period_s(self) -> float:
        """Controller period [s]."""
        return self._period

    def reset(self, q: np.ndarray) -> None:
        """Rest at posture ``q`` with the servo settled holding it, time back to 0."""
        self.time_s = 0.0
        self.plant.reset(q)
        hold = self.plant.gravity(self.plant.q)
        self.servo.settle(hold)
        self.monitor.reset()
        self._qd = np.array(q, dtype=float)
        self._reading = np.array(self.monitor.sample(hold))

    # -- RobotInterface --------------------------------------------------------------

    def read_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions [rad] and velocities [rad/s] now."""
        return self.plant.q.copy(), self.plant.v.copy()

    def read_torque_monitor(self) -> np.ndarray:
        """The latest monitor reading [monitor unit]."""
        return self._reading.copy()

    def write_reference(self, qd: np.ndarray) -> None:
        """The position reference for the next period [rad]."""
        self._qd = np.array(qd, dtype=float)
        if isinstance(self.servo, IdealServo):
            self.servo.new_reference(self._qd, self.plant.q, self.plant.v)

    def wait(self) -> None:
        """Run the servo and the plant for one controller period."""
        dt = self.servo_period_s
        plant, servo, qd = self.plant, self.servo, self._qd
        tau = np.zeros(self.robot.nq)
        total = np.zeros(self.robot.nq)
        for i in range(self._substeps):
            t = self.time_s + i * dt
            tau_ext = self._external(t)
            tau = servo.torque(qd, plant.q, plant.v, tau_ext)
            total += tau
            plant.step(tau, tau_ext, dt)
        self.time_s += self._period
        applied = total / self._substeps if self._mean_monitor else tau
        self._reading = np.array(self.monitor.sample(applied))

    # -- simulation only -------------------------------------------------------------

    def force_now(self) -> np.ndarray:
        """The external force at the current time [N]."""
        return np.zeros(3) if self.force is None else self.force(self.time_s)

    def exact_external_torque(self) -> np.ndarray:
        """The true external joint torque now [N·m]: eq. (8) with the true model (an oracle)."""
        tau = self._external(self.time_s)
        return np.zeros(self.robot.nq) if tau is None else tau

    def _external(self, t: float) -> np.ndarray | None:
        if self.force is None:
            return None
        f = self.force(t)
        if not f.any():
            return None
        return self.plant.external_torque(f, self._frame_id)


def _force_frame_id(robot: Robot, force: Push | None) -> int:
    """Where the force acts: its own frame, or the robot's tip by default."""
    if force is None or force.frame is None:
        return robot.tip_frame_id
    return robot.frame_id(force.frame)


def _tips(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tip positions [m] along a trajectory (at the tip, wherever the force acts)."""
    data = robot.model.createData()
    frame_id = robot.tip_frame_id
    out = np.empty((q.shape[0], 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(robot.model, data, q[k])
        out[k] = data.oMf[frame_id].translation
    return out


def make_controller(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    law: str = DEFAULT_LAW,
    estimates: Estimates | None = None,
    servo: str = "ppi",
    controller_period_s: float = DEFAULT_CONTROLLER_PERIOD_S,
    servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
    monitor_sampling: str = DEFAULT_MONITOR_SAMPLING,
    external_torque: Callable[[], np.ndarray] | None = None,
) -> ForceFreeController:
    """The controller :func:`run_forcefree` runs on ``robot``, fresh.

    Exact estimates for the named servo when ``estimates`` is None; the robot's model for a
    model-based law; ``external_torque`` (the simulator's oracle) for an oracle law only.
    """
    est = true_estimates(robot, servo=servo) if estimates is None else estimates
    return ForceFreeController(
        robot.servo,
        est.friction,
        est.gravity,
        cf=cf,
        cd=cd,
        cg=cg,
        period_s=controller_period_s,
        law=law,
        external_torque=external_torque if law in ORACLE_LAWS else None,
        servo_period_s=servo_period_s,
        model=robot.model if law in MODEL_BASED_LAWS else None,
        monitor_sampling=monitor_sampling,
    )


def run_forcefree(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    duration_s: float,
    force: Push | None = None,
    servo: str = "ppi",
    law: str = DEFAULT_LAW,
    estimates: Estimates | None = None,
    controller_period_s: float = DEFAULT_CONTROLLER_PERIOD_S,
    servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
    monitor_noise: float = 0.0,
    monitor_filter_s: float = 0.0,
    seed: int = 0,
    step_callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
    monitor_sampling: str = DEFAULT_MONITOR_SAMPLING,
) -> Trajectory:
    """Run the forcefree law on a simulated arm from rest at home, and record it.

    ``step_callback(t, q, force)``, if given, sees each sample as it is recorded (time [s],
    joint positions [rad], external force [N, world]); a live viewer uses it.
    """
    arm = SimulatedArm(
        robot,
        servo=servo,
        force=force,
        controller_period_s=controller_period_s,
        servo_period_s=servo_period_s,
        monitor_noise=monitor_noise,
        monitor_filter_s=monitor_filter_s,
        seed=seed,
        monitor_sampling=monitor_sampling,
    )
    controller = make_controller(
        robot,
        cf=cf,
        cd=cd,
        cg=cg,
        law=law,
        estimates=estimates,
        servo=servo,
        controller_period_s=controller_period_s,
        servo_period_s=servo_period_s,
        monitor_sampling=monitor_sampling,
        external_torque=arm.exact_external_torque,
    )
    n_steps = round(scalar("duration_s", duration_s, positive=True) / controller_period_s) + 1
    n = robot.nq
    t = np.empty(n_steps)
    qs, dqs, qds, mons = (np.empty((n_steps, n)) for _ in range(4))
    forces = np.empty((n_steps, 3))
    lower, upper = robot.lower_limits, robot.upper_limits
    stable, trip_time, reason = True, None, ""
    k = 0
    for k in range(n_steps):
        q, dq = arm.read_state()
        mon = arm.read_torque_monitor()
        t[k], qs[k], dqs[k], mons[k] = arm.time_s, q, dq, mon
        forces[k] = arm.force_now()
        if step_callback is not None:
            step_callback(float(t[k]), qs[k], forces[k])
        if not (np.isfinite(q).all() and np.isfinite(dq).all()):
            qd = q
            reason = "non-finite state"
        else:
            qd = controller.step(q, dq, mon)
            if np.any(qd < lower) or np.any(qd > upper):
                reason = "reference outside the joint range"
            elif np.max(np.abs(qd - q)) > MAX_FOLLOWING_ERROR_RAD:
                reason = f"following error above {MAX_FOLLOWING_ERROR_RAD} rad"
        qds[k] = qd
        if reason:
            stable, trip_time = False, float(arm.time_s)
            break
        arm.write_reference(qd)
        if k < n_steps - 1:
            arm.wait()
    end = n_steps if stable else k + 1
    qs = qs[:end]
    return Trajectory(
        t=t[:end],
        q=qs,
        dq=dqs[:end],
        qd=qds[:end],
        tau_monitor=mons[:end],
        force=forces[:end],
        tip=_tips(robot, np.nan_to_num(qs)),
        stable=stable,
        trip_time_s=trip_time,
        trip_reason=reason,
    )


def run_ideal(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    duration_s: float,
    force: Push | None = None,
    controller_period_s: float = DEFAULT_CONTROLLER_PERIOD_S,
    servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
) -> Trajectory:
    """Integrate eq. (6) from rest at home under the same force, sampled like a run."""
    arm = IdealArm(robot, cf, cd, cg)
    arm.reset(robot.home)
    frame_id = _force_frame_id(robot, force)
    substeps = round(controller_period_s / servo_period_s)
    n_steps = round(duration_s / controller_period_s) + 1
    n = robot.nq
    t = np.empty(n_steps)
    qs, dqs = np.empty((n_steps, n)), np.empty((n_steps, n))
    forces = np.zeros((n_steps, 3))
    time = 0.0
    for k in range(n_steps):
        t[k], qs[k], dqs[k] = time, arm.q, arm.v
        if force is not None:
            forces[k] = force(time)
        if k == n_steps - 1:
            break
        for i in range(substeps):
            ti = time + i * servo_period_s
            f = None if force is None else force(ti)
            tau_f = None if f is None or not f.any() else arm.external_torque(f, frame_id)
            arm.step(tau_f, servo_period_s)
        time += controller_period_s
    return Trajectory(
        t=t,
        q=qs,
        dq=dqs,
        qd=qs.copy(),
        tau_monitor=np.zeros((n_steps, n)),
        force=forces,
        tip=_tips(robot, qs),
    )
