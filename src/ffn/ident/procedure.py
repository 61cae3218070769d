"""Section 2.4 on any arm: identify T, then gravity, then friction, through position commands.

The order differs from the paper's text (friction, then gravity) for a reason: the time
constants T of eq. (11) say how long the torque monitor takes to become steady, which the
gravity experiment needs to know (it holds each posture for a few T); the identified gravity
then serves as a cross-check of the friction experiment, which itself cancels gravity by
pairing passes in opposite directions through the same postures (docs/identification.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ffn.errors import ParameterError
from ffn.ident.commission import CommissionConfig, commission
from ffn.ident.fits import (
    ExponentialFit,
    GravityFit,
    fit_friction,
    fit_gravity,
    fit_stribeck,
    fit_time_constant,
    select_postures,
)
from ffn.ident.motion import Driver, Recording
from ffn.ident.results import FrictionJoint, HeldOut, Identification
from ffn.ident.sweep import onto, pair_passes
from ffn.interface import RobotInterface
from ffn.models.gravity import GravityRegressor
from ffn.models.servo import ServoGains
from ffn.robot import Robot

__all__ = ["IdentifyConfig", "identify"]

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class IdentifyConfig:
    """The experiment's settings; each value is chosen, for the reason beside it."""

    #: Step of each joint for the transient experiment [rad]: large enough that the
    #: change of gravity and the friction of the move leave a clear transient.
    transient_step_rad: float = 0.4
    #: Duration of that step [s]: brisk, so that the servo's integrator lags far behind.
    transient_move_s: float = 0.2
    #: Samples skipped after the step [s]: the P-PI loop's fast modes (time constants of
    #: 10-30 ms with the MK3S gains) have died out by then.
    transient_skip_s: float = 0.3
    #: First hold after the step [s]; extended until it spans 6 fitted T.
    transient_hold_s: float = 3.0
    #: Longest hold before giving up [s].
    transient_max_hold_s: float = 40.0
    #: Half-width of the posture envelope around home [rad]: a working envelope that keeps
    #: random postures away from wrap-around and far reaches.
    envelope_rad: float = 1.5
    #: Margin kept from each joint limit, as a fraction of the range.
    limit_margin: float = 0.05
    #: Random candidate postures for the D-optimal choice.
    n_candidates: int = 300
    #: Equations per unknown of eq. (10) (a and b): three, for averaging.
    equations_per_unknown: float = 3.0
    #: Held-out postures, on a straight line in joint space (the Fig. 5-like sweep).
    heldout_count: int = 10
    #: Hold at each posture, in units of the largest identified T: the monitor's residual
    #: transient has decayed to e^-3 = 5 % of its (already small) start.
    settle_time_constants: float = 3.0
    #: Averaging window at the end of each hold [s].
    average_s: float = 0.5
    #: Half-length of the slow sweep through each gravity posture [rad]; 0: a static hold
    #: there instead. At rest a joint that sticks carries whatever torque its last motion
    #: left in its friction, up to the static friction (measured on the ``typical`` MK3S:
    #: 4.49 and 2.41 N·m at one posture after two approaches, around a true 3.72), so a
    #: held reading is gravity plus an unknown; sliding at the same speed up and back, the
    #: friction changes sign and the pair's mean is gravity (docs/identification.md).
    #: Chosen: 60 mrad, which leaves 45 mrad (0.45 s) of both passes at constant speed after
    #: the ramps and the friction passes' settling skip.
    gravity_sweep_rad: float = 0.06
    #: Speed of that sweep [rad/s]: the slowest eq. (3) pass speed, five times the 0.02
    #: rad/s Stribeck velocity of the truth profiles, so the friction is the sliding one; the
    #: Coriolis terms do not cancel (quadratic in v), of order v^2 = 1e-2 (rad/s)^2 times the
    #: inertia's derivatives (an estimate, not measured).
    gravity_sweep_speed: float = 0.1
    #: Peak reference speed of posture moves [rad/s].
    move_speed: float = 1.0
    #: Shortest posture move [s].
    move_min_s: float = 0.3
    #: Friction experiment speeds [rad/s]: spread over the slow jogging range of section
    #: 2.3 (below 1/5 of rated speed); capped at 1/5 of each joint's velocity limit.
    friction_speeds: tuple[float, ...] = (0.1, 0.2, 0.3, 0.45, 0.6)
    #: Half-range of the constant-velocity passes around home [rad].
    friction_half_range_rad: float = 0.35
    #: Speed ramp-up and ramp-down of each pass [s].
    friction_accel_s: float = 0.15
    #: Samples skipped at the start of each pass's constant speed [s]: the velocity loop's
    #: integrator settles on the new friction level first.
    friction_skip_s: float = 0.3
    #: Slow passes for the Stribeck curve [rad/s], after every joint's eq. (3) passes:
    #: octaves below the slowest of those (0.1 rad/s) down to the estimate's smoothing band
    #: (0.01 rad/s, ffn.models.friction), where friction's low-speed rise shows (chosen;
    #: docs/identification.md). Empty: no Stribeck stage, eq. (3) alone.
    stribeck_speeds: tuple[float, ...] = (0.01, 0.02, 0.04)
    #: Samples of each slow pass after its ramp and settling skip [s] (chosen: short, to keep
    #: the added motion small; 300 samples at 1 ms average the monitor's noise).
    stribeck_window_s: float = 0.3
    #: Seed of the candidate postures.
    seed: int = 0

    def __post_init__(self) -> None:
        """Refuse a gravity sweep that is negative, not finite, or without a speed."""
        for name in ("gravity_sweep_rad", "gravity_sweep_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
        if self.gravity_sweep_rad > 0 and not self.gravity_sweep_speed > 0:
            raise ParameterError(
                f"gravity_sweep_speed must be > 0 with a sweep, got {self.gravity_sweep_speed!r}"
            )


def _envelope(robot: Robot, cfg: IdentifyConfig) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = robot.lower_limits, robot.upper_limits
    margin = cfg.limit_margin * (upper - lower)
    lo = np.maximum(lower + margin, robot.home - cfg.envelope_rad)
    hi = np.minimum(upper - margin, robot.home + cfg.envelope_rad)
    return lo, hi


def _nearest_neighbour_order(start: np.ndarray, postures: np.ndarray) -> list[int]:
    left = list(range(postures.shape[0]))
    order, here = [], start
    while left:
        i = min(left, key=lambda k: float(np.abs(postures[k] - here).max()))
        order.append(i)
        left.remove(i)
        here = postures[i]
    return order


class _Experiment:
    """Shared state of one identification run: the driver, settings and progress."""

    def __init__(
        self,
        robot: Robot,
        arm: RobotInterface,
        cfg: IdentifyConfig,
        progress: Progress | None,
        truth_gravity: Callable[[np.ndarray], np.ndarray] | None = None,
        servo: ServoGains | None = None,
    ) -> None:
        self.robot = robot
        self.servo = robot.servo if servo is None else servo
        self.truth_gravity = truth_gravity
        self.cfg = cfg
        lo, hi = _envelope(robot, cfg)
        self.lo, self.hi = lo, hi
        self.driver = Driver(arm, robot.lower_limits, robot.upper_limits)
        self.progress = progress

    def tick(self, stage: str, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(stage, done, total)

    def move(self, target: np.ndarray) -> Recording:
        return self.driver.move_to(target, self.cfg.move_speed, self.cfg.move_min_s)

    def integral_part(self, rec: Recording) -> np.ndarray:
        """The servo's integral action [N·m]: the monitor minus the P part of Fig. 1.

        The P part Ktau Kv (Kp (qd - q) - dq) follows from the documented gains, the
        reference the identification wrote and the measured q and dq; what is left of the
        monitor is the integrator's torque, whose approach to a new gravity load is the
        transient (I - e^{At}) g(q) of eq. (11).
        """
        s = self.servo
        p_part = s.ktau * s.kv * (s.kp * (rec.qd - rec.q) - rec.dq)
        return rec.monitor * s.monitor_scale - p_part

    def gravity_readings(
        self, center: np.ndarray, hold_s: float
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """(q [rad], joint torque [N·m]) pairs whose torque is gravity at q.

        With :attr:`IdentifyConfig.gravity_sweep_rad` 0, one steady reading after a hold at
        ``center``. Otherwise every joint sweeps through ``center`` at constant speed, up
        and back along the same line; where both passes cruise, each sample of the first is
        paired with the second at the same place along the line (the mean of every joint's
        offset) and the two torques averaged (:func:`~ffn.ident.sweep.pair_passes`).
        """
        cfg = self.cfg
        if cfg.gravity_sweep_rad == 0:
            self.move(center)
            return [self.steady_reading(hold_s)]
        start = center - cfg.gravity_sweep_rad
        self.move(start)
        self.driver.hold(0.1)
        up = self.driver.line(
            center + cfg.gravity_sweep_rad, cfg.gravity_sweep_speed, cfg.friction_accel_s
        )
        self.driver.hold(0.1)
        back = self.driver.line(start, cfg.gravity_sweep_speed, cfg.friction_accel_s)
        skip = (cfg.friction_accel_s, cfg.friction_skip_s)
        windows = (self.driver.cruise_window(up, *skip), self.driver.cruise_window(back, *skip))
        out = pair_passes(up, back, windows, center, self.robot.servo.monitor_scale)
        if not out:
            raise ParameterError(
                f"the gravity sweep of {cfg.gravity_sweep_rad} rad at "
                f"{cfg.gravity_sweep_speed} rad/s leaves no samples where both passes cruise"
            )
        return out

    def steady_reading(self, hold_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Hold, then average q and the joint torque [N·m] over the hold's last window."""
        rec = self.driver.hold(hold_s)
        tail = rec.after(max(0.0, rec.t[-1] - self.cfg.average_s))
        return tail.q.mean(axis=0), tail.monitor.mean(axis=0) * self.robot.servo.monitor_scale


def _time_constants(exp: _Experiment) -> tuple[list[ExponentialFit], list[bool]]:
    cfg, robot, drv = exp.cfg, exp.robot, exp.driver
    n = robot.nq
    fits, excited = [], []
    for j in range(n):
        exp.tick("time constants", j, n)
        records: list[tuple[np.ndarray, np.ndarray]] = []
        base = np.clip(robot.home, exp.lo, exp.hi)
        step = min(cfg.transient_step_rad, 0.5 * float(exp.hi[j] - exp.lo[j]))
        exp.move(base)
        exp.steady_reading(cfg.transient_hold_s)
        fit: ExponentialFit | None = None
        for sign in (1.0, -1.0):
            target = base.copy()
            target[j] = np.clip(base[j] + sign * step, exp.lo[j], exp.hi[j])
            drv.move_to(target, 1e9, cfg.transient_move_s)
            rec = drv.hold(cfg.transient_hold_s)
            while True:
                tail = rec.after(cfg.transient_skip_s)
                fit = fit_time_constant([*records, (tail.t, exp.integral_part(tail)[:, j])])
                if 6.0 * fit.time_constant <= tail.t[-1] or rec.t[-1] >= cfg.transient_max_hold_s:
                    break
                more = drv.hold(rec.t[-1])  # double the hold
                rec = Recording(
                    np.concatenate([rec.t, rec.t[-1] + more.t]),
                    np.vstack([rec.q, more.q]),
                    np.vstack([rec.dq, more.dq]),
                    np.vstack([rec.qd, more.qd]),
                    np.vstack([rec.monitor, more.monitor]),
                )
            records.append((tail.t, exp.integral_part(tail)[:, j]))
        assert fit is not None
        fit = fit_time_constant(records)
        fits.append(fit)
        # excited when the fit pins T down: standard error below 5 % of T (chosen: the
        # accuracy asked of a noisy identification)
        excited.append(fit.time_constant_std < 0.05 * fit.time_constant)
    exp.tick("time constants", n, n)
    # a joint whose transient is too weak to fit (its torque hardly changes, e.g. a
    # vertical axis) takes the median of the others: its T then hardly matters either
    good = [f.time_constant for f, e in zip(fits, excited, strict=True) if e]
    if good and not all(excited):
        fallback = float(np.median(good))
        fits = [
            f if e else ExponentialFit(fallback, f.amplitudes, f.residual_rms, float("inf"))
            for f, e in zip(fits, excited, strict=True)
        ]
    return fits, excited


def _gravity(
    exp: _Experiment, t_max: float, unrestricted: GravityRegressor | None
) -> tuple[GravityFit, np.ndarray, HeldOut, float, dict[str, float]]:
    cfg, robot = exp.cfg, exp.robot
    reg = robot.gravity_regressor()
    n = robot.nq
    rng = np.random.default_rng(cfg.seed)
    candidates = rng.uniform(exp.lo, exp.hi, size=(cfg.n_candidates, n))
    c_cand = [reg(q) for q in candidates]
    n_unknown = reg.n_base + n
    count = max(2, math.ceil(cfg.equations_per_unknown * n_unknown / n))
    chosen = select_postures(c_cand, count)
    # held-out sweep: a straight line between two candidates that were not chosen
    rest = [i for i in range(cfg.n_candidates) if i not in chosen]
    a_end, b_end = candidates[rest[0]], candidates[rest[1]]
    sweep = a_end + np.linspace(0.0, 1.0, cfg.heldout_count)[:, None] * (b_end - a_end)
    fit_q = candidates[chosen]
    order = _nearest_neighbour_order(exp.driver.qd, fit_q)
    hold_s = cfg.settle_time_constants * t_max + cfg.average_s
    total = count + cfg.heldout_count
    q_fit, y_fit = [], []
    for i, k in enumerate(order):
        exp.tick("gravity", i, total)
        for q, y in exp.gravity_readings(fit_q[k], hold_s):  # each pair its own equation
            q_fit.append(q)
            y_fit.append(y)
    q_held, y_held = [], []
    for i, q_cmd in enumerate(sweep):
        exp.tick("gravity", count + i, total)
        readings = exp.gravity_readings(q_cmd, hold_s)  # one held-out point: their mean
        q_held.append(np.mean([q for q, _ in readings], axis=0))
        y_held.append(np.mean([y for _, y in readings], axis=0))
    exp.tick("gravity", total, total)
    gfit = fit_gravity([reg(q) for q in q_fit], y_fit)
    measured = np.array(y_held)
    predicted = np.array([reg(q) @ gfit.a + gfit.b for q in q_held])
    truth = (
        None if exp.truth_gravity is None else np.array([exp.truth_gravity(qk) for qk in q_held])
    )
    heldout = HeldOut(np.array(q_held), measured, predicted, truth)
    everything = np.vstack([np.array(y_fit), measured])
    gravity_range = float(np.max(everything.max(axis=0) - everything.min(axis=0)))
    free: dict[str, float] = {}
    if unrestricted is not None:
        ufit = fit_gravity([unrestricted(q) for q in q_fit], y_fit)
        free = dict(zip(unrestricted.names, ufit.a.tolist(), strict=True))
    return gfit, np.array(q_fit), heldout, gravity_range, free


def _friction(exp: _Experiment, gravity_fit: GravityFit) -> list[FrictionJoint]:
    cfg, robot, drv = exp.cfg, exp.robot, exp.driver
    reg = robot.gravity_regressor()
    n = robot.nq
    vmax = np.asarray(robot.model.velocityLimit, dtype=float)
    out = []
    for j in range(n):
        exp.tick("friction", j, n)
        half = min(cfg.friction_half_range_rad, 0.5 * float(exp.hi[j] - exp.lo[j]))
        base = np.clip(robot.home, exp.lo + half, exp.hi - half)
        start = base.copy()
        start[j] -= half
        exp.move(start)
        exp.steady_reading(cfg.settle_time_constants * 0.5)
        speeds = _speeds(cfg, vmax, j)
        v_all, h_all, v_sub, t_sub = [], [], [], []
        for v in speeds:
            plus = drv.ramp(j, v, 2 * half, cfg.friction_accel_s)
            drv.hold(0.1)
            minus = drv.ramp(j, v, -2 * half, cfg.friction_accel_s)
            drv.hold(0.1)
            wp, wn, speed, torque = _paired(exp, j, plus, minus)
            v_all.append(speed)
            h_all.append(torque)
            sj = robot.servo.monitor_scale[j]
            for rec, w in ((plus, wp), (minus, wn)):
                g_hat = np.array([reg(q)[j] @ gravity_fit.a for q in rec.q[w][::10]])
                v_sub.append(rec.dq[w, j][::10])
                t_sub.append(sj * rec.monitor[w, j][::10] - g_hat - gravity_fit.b[j])
        speed = np.concatenate(v_all)
        torque = np.concatenate(h_all)
        fit = fit_friction(speed, torque)
        check = fit_friction(np.concatenate(v_sub), np.concatenate(t_sub))
        out.append(FrictionJoint(speed, torque, fit, "paired +v/-v passes", check))
    exp.tick("friction", n, n)
    return out


def _speeds(cfg: IdentifyConfig, vmax: np.ndarray, j: int) -> list[float]:
    """Joint ``j``'s eq. (3) pass speeds: the configured ones up to 1/5 of its limit."""
    speeds = [v for v in cfg.friction_speeds if not (vmax[j] > 0 and v > 0.2 * vmax[j])]
    return speeds if speeds else [0.2 * float(vmax[j])]


def _paired(
    exp: _Experiment, j: int, plus: Recording, minus: Recording
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A +v and a -v pass of joint ``j`` paired through the same postures.

    Returns both passes' cruise masks, and per sample of the +v pass inside the -v pass's
    range half the velocity difference [rad/s] and half the torque difference [N·m]:
    gravity and the offset cancel whatever the joint's axis (docs/identification.md).
    """
    cfg, drv = exp.cfg, exp.driver
    wp = drv.cruise_window(plus, cfg.friction_accel_s, cfg.friction_skip_s)
    wn = drv.cruise_window(minus, cfg.friction_accel_s, cfg.friction_skip_s)
    sj = exp.robot.servo.monitor_scale[j]
    qp, mp, dp = plus.q[wp, j], sj * plus.monitor[wp, j], plus.dq[wp, j]
    qn, mn, dn = minus.q[wn, j], sj * minus.monitor[wn, j], minus.dq[wn, j]
    inside, back = onto(qp, qn, np.column_stack([mn, dn]))
    return wp, wn, 0.5 * (dp[inside] - back[:, 1]), 0.5 * (mp[inside] - back[:, 0])


def _stribeck(exp: _Experiment, fast: list[FrictionJoint]) -> list[FrictionJoint]:
    """Slow paired passes per joint, and the Stribeck curve tested against eq. (3).

    Run after every joint's eq. (3) passes, so that those (and their fit) are what they were
    without this stage. Each slow pass is short: its ramps, the settling skip and
    ``stribeck_window_s`` of samples.
    """
    cfg, robot, drv = exp.cfg, exp.robot, exp.driver
    n = robot.nq
    vmax = np.asarray(robot.model.velocityLimit, dtype=float)
    span = cfg.friction_accel_s + cfg.friction_skip_s + cfg.stribeck_window_s  # a pass [s]
    out = []
    for j in range(n):
        exp.tick("stribeck", j, n)
        fj = fast[j]
        longest = max(cfg.stribeck_speeds) * span
        base = np.clip(robot.home, exp.lo + longest, exp.hi - longest)
        exp.move(base)
        exp.steady_reading(cfg.settle_time_constants * 0.5)
        v_all, h_all = [fj.speed], [fj.torque]
        for v in cfg.stribeck_speeds:
            plus = drv.ramp(j, v, v * span, cfg.friction_accel_s)
            drv.hold(0.1)
            minus = drv.ramp(j, v, -v * span, cfg.friction_accel_s)
            drv.hold(0.1)
            _, _, speed, torque = _paired(exp, j, plus, minus)
            v_all.append(speed)
            h_all.append(torque)
        passes = len(_speeds(cfg, vmax, j)) + len(cfg.stribeck_speeds)
        fit = fit_stribeck(np.concatenate(v_all), np.concatenate(h_all), passes)
        out.append(
            replace(
                fj,
                stribeck=fit,
                slow_speed=np.concatenate(v_all[1:]),
                slow_torque=np.concatenate(h_all[1:]),
            )
        )
    exp.tick("stribeck", n, n)
    return out


def identify(
    robot: Robot,
    arm: RobotInterface | None = None,
    *,
    noise_sigma: float = 0.0,
    seed: int = 0,
    config: IdentifyConfig | None = None,
    progress: Progress | None = None,
    commissioning: bool | CommissionConfig = True,
) -> Identification:
    """Commission the servo, then identify T, gravity and friction (section 2.4), in order.

    Args:
        robot: the arm's kinematics, limits, home posture and servo documentation; its
            inertias and true friction are never read (only the simulated arm has them).
        arm: the arm to drive; by default a simulated P-PI arm of ``robot`` at rest at home.
        noise_sigma: for the default simulated arm, monitor noise [monitor unit].
        seed: for the default simulated arm, the noise seed.
        config: the experiment's settings.
        progress: called as progress(stage, done, total).
        commissioning: measure the servo first (:func:`ffn.ident.commission.commission`,
            with these settings if given) and identify with what it measured; False takes
            the servo's documentation as it is.

    """
    cfg = IdentifyConfig() if config is None else config
    truth_gravity = None
    if arm is None:
        # the one import of the truth side: the default simulated arm (and its true gravity,
        # for the report's held-out check)
        from ffn.sim import PinocchioBackend, SimulatedArm

        arm = SimulatedArm(robot, servo="ppi", monitor_noise=noise_sigma, seed=seed)
        truth_gravity = PinocchioBackend(robot).gravity
    start = time.perf_counter()
    comm = None
    if commissioning is not False:
        comm_cfg = None if commissioning is True else commissioning
        comm = commission(robot, arm, config=comm_cfg, progress=progress)
    servo = None if comm is None else comm.servo
    exp = _Experiment(robot, arm, cfg, progress, truth_gravity, servo)
    t_fits, excited = _time_constants(exp)
    t_max = max(f.time_constant for f in t_fits)
    unrestricted = None
    if robot.gravity_assume_zero:
        unrestricted = GravityRegressor.from_model(robot.model)
    gfit, q_fit, heldout, g_range, free = _gravity(exp, t_max, unrestricted)
    friction = _friction(exp, gfit)
    if cfg.stribeck_speeds:
        friction = _stribeck(exp, friction)
    return Identification(
        robot=robot.name,
        monitor_scale=np.array(robot.servo.monitor_scale),
        regressor=robot.gravity_regressor(),
        time_constant_fits=t_fits,
        time_constant_excited=excited,
        gravity_fit=gfit,
        fit_postures=q_fit,
        heldout=heldout,
        gravity_range=g_range,
        friction=friction,
        unrestricted=free,
        simulated_s=exp.driver.elapsed_s + (0.0 if comm is None else comm.simulated_s),
        wall_s=time.perf_counter() - start,
        commissioning=comm,
        period_s=float(arm.period_s),
    )
