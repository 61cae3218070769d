"""Dynamic identification through :class:`ffn.RobotInterface`: the arm's inertial parameters.

What the faithful law needs to scale inertia (cf != 1) is H(q) and h(q, dq) (docs/faithful.md).
An industrial arm's URDF inertias are usually missing or wrong, so they are identified on the
arm itself, through the only door a controller has: position references in, positions and
the servo's torque monitor out. :func:`identify_dynamics`

1. commissions the servo (:func:`ffn.ident.commission`): the monitor's delay and sampling,
   which say when a reading's torque acted;
2. plans its own excitation motions (:mod:`ffn.ident.excitation`): finite Fourier series
   whose amplitudes minimise the condition number of the base regressor
   (:mod:`ffn.ident.dynamic_regressor`), inside the joint, speed and acceleration bounds and
   clear of the floor; one or more to fit on, one more held out;
3. runs them as position references through the servo, which follows with a lag: the fit
   uses what the arm did (its measured q), never what was asked;
4. filters, differentiates and aligns (:mod:`ffn.ident.dynamics_data`), and fits the base
   parameters by weighted least squares, either jointly with viscous and Coulomb friction
   and a torque offset per joint (gravity is part of the rigid-body regressor), or on the
   torque left after subtracting given friction and gravity estimates (section 2.4's);
5. makes the result physically consistent (:mod:`ffn.ident.consistency`) and checks the
   mass matrix on sampled postures;
6. predicts the held-out motion's torque, as % of its torque range.
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ffn._validate import frozen
from ffn.ident.commission import CommissionConfig, Commissioning, commission
from ffn.ident.consistency import (
    ConsistentFit,
    consistent_parameters,
    min_eigenvalues,
    sample_postures,
)
from ffn.ident.dynamic_regressor import DynamicRegressor
from ffn.ident.dynamics_data import FilteredMotion, filter_motion
from ffn.ident.dynamics_fit import TorquePrediction, WeightedFit, fit_parameters, predict
from ffn.ident.dynamics_params import IdentifiedDynamics
from ffn.ident.excitation import ExcitationBounds, PlannedExcitation, plan_excitation
from ffn.ident.motion import Driver, Recording
from ffn.interface import RobotInterface
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel
from ffn.records import ArmModel, Estimates
from ffn.robot import Robot
from ffn.timing import Timing

__all__ = ["DynamicIdentification", "DynamicsConfig", "identify_dynamics"]

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class DynamicsConfig:
    """The experiment's settings; each value is chosen, for the reason beside it."""

    #: Harmonics of each fit motion: 5 over a 10 s period spans 0.1-0.5 Hz, slow enough for
    #: the servo to follow closely, rich enough to separate inertia, Coriolis and friction.
    harmonics: int = 5
    #: Base frequency of the fit motions [Hz] (a 10 s period each).
    fit_frequency_hz: float = 0.1
    #: Fit motions, each planned from its own seed.
    fit_motions: int = 1
    #: The held-out motion: another period and another seed (5 s, 4 harmonics: 0.2-0.8 Hz,
    #: so the fit is checked on faster accelerations than it saw).
    heldout_frequency_hz: float = 0.2
    heldout_harmonics: int = 4
    #: Half-width of the posture envelope around home [rad] (chosen: a working envelope,
    #: inside section 2.4's 1.5 rad, that leaves the KR 6's upper arm room above the floor),
    #: and the margin kept from each joint limit as a fraction of its range (section 2.4's).
    envelope_rad: float = 1.2
    limit_margin: float = 0.05
    #: Share of each joint's URDF velocity limit the motion may use: half, so that a servo's
    #: overshoot stays inside the limit.
    speed_fraction: float = 0.5
    #: Acceleration bound as a share of what the joint's rated torque gives its nominal
    #: inertia (URDF effort over the servo's Ktau; a URDF has no acceleration limit), and at
    #: most ``max_acceleration_rad_s2``: torque left for gravity and the servo's correction.
    acceleration_fraction: float = 0.3
    max_acceleration_rad_s2: float = 15.0
    #: Height kept above the floor (the robot's ``floor_z_m``, z = 0 of the base unless its
    #: file says otherwise) by every moving frame's origin [m].
    floor_margin_m: float = 0.05
    #: States per period on which the planner evaluates the condition number; random starts;
    #: L-BFGS-B iterations (10: most of the gain, at a few seconds on a 6-axis arm).
    plan_samples: int = 40
    plan_starts: int = 8
    plan_iterations: int = 10
    heldout_iterations: int = 0
    #: Rest before and after each motion [s]: the filters start and end on a still arm.
    settle_s: float = 0.5
    #: Moves to a motion's start: peak speed [rad/s] and shortest duration [s].
    move_speed: float = 1.0
    move_min_s: float = 0.3
    #: Low-pass of the regressor and torque [Hz]: ten times the fit's top harmonic (six
    #: times the held-out's), and below the servo's velocity loop (Kv = 150 1/s, 24 Hz) and
    #: the gears' modes (tens of Hz).
    cutoff_hz: float = 5.0
    #: Low-pass of the positions before differentiation [Hz]: far above the cut-off, so
    #: that the velocity keeps how the arm crossed zero, where the Coulomb term flips within
    #: milliseconds (at 10 Hz the KR 6's inertias came out 3 % off noise-free; 0.4 % at 40).
    differentiation_cutoff_hz: float = 40.0
    #: One sample kept in ten (10 ms at 1 ms), still 20 per period of the cut-off.
    decimation: int = 10
    #: Samples dropped at each end of a record [s] (the filters' start-up).
    edge_s: float = 0.25
    #: A joint's rows are fit data only where it moves faster than this [rad/s]: 2.5 times
    #: a gear's Stribeck velocity (0.02 rad/s, docs/truth.md), where its friction is the
    #: steady curve within 0.2 % of its stiction excess; slower, static friction holds
    #: what no function of the velocity predicts.
    min_speed_rad_s: float = 0.05
    #: Monitor delays tried around the commissioned one, +-range in steps [periods].
    delay_range_periods: float = 1.0
    delay_step_periods: float = 0.0625
    #: Postures on which H is checked positive definite.
    pd_postures: int = 200
    #: Seed of the plans (fit motion i takes seed + i, the held-out one seed + 100).
    seed: int = 0


@dataclass(frozen=True, eq=False)
class DynamicIdentification:
    """What the dynamic identification found, with its evidence (SI units).

    Attributes:
        robot: the robot's name.
        regressor: the base regressor the fit used.
        mode: ``"joint"`` (inertia, friction and offset fitted together) or ``"subtract"``
            (the given friction and gravity subtracted first).
        fit: the weighted least-squares fit (parameters, standard errors, delay).
        consistent: the physically consistent full vector (the law's).
        ls_min_eigenvalue: smallest eigenvalue of the least-squares H over the sampled
            postures [kg·m^2] (<= 0: least squares alone is not physical).
        consistent_min_eigenvalue: the same for the consistent parameters.
        plans: the planned fit motions, then the held-out one.
        heldout: the held-out torque, measured and predicted by the consistent parameters.
        heldout_ls: the same predicted by the least-squares parameters.
        commissioning: what commissioning measured, or None.
        known: the subtracted estimates (mode ``"subtract"``), or None.
        simulated_s: seconds of arm motion (commissioning included).
        wall_s: wall-clock seconds.
        period_s: the controller period [s].

    """

    robot: str
    regressor: DynamicRegressor
    mode: str
    fit: WeightedFit
    consistent: ConsistentFit
    ls_min_eigenvalue: float
    consistent_min_eigenvalue: float
    plans: tuple[PlannedExcitation, ...]
    heldout: TorquePrediction
    heldout_ls: TorquePrediction | None = None
    commissioning: Commissioning | None = None
    known: Estimates | None = None
    simulated_s: float = 0.0
    wall_s: float = 0.0
    period_s: float = field(default_factory=lambda: Timing().controller_period_s)

    @property
    def beta(self) -> np.ndarray:
        """The least-squares base parameters [SI]."""
        return np.array(self.fit.parameters[: self.regressor.n_base])

    @property
    def beta_std(self) -> np.ndarray:
        """Their standard errors [SI]."""
        return np.array(self.fit.std[: self.regressor.n_base])

    @property
    def heldout_torque_error_pct(self) -> float:
        """Held-out RMS torque error of the worst joint, % of that joint's torque range."""
        return self.heldout.error_pct

    def dynamics(self) -> IdentifiedDynamics:
        """What ``law="faithful-identified"`` needs: a model of the identified inertias."""
        return IdentifiedDynamics.create(
            self.regressor.model,
            self.consistent.full,
            self.regressor.names,
            self.consistent.beta,
            self.beta,
            self.beta_std,
            method=(
                f"dynamic identification ({self.mode} fit, log-Cholesky consistent), "
                f"held-out error {self.heldout_torque_error_pct:.3g} %"
            ),
            heldout_torque_error_pct=self.heldout_torque_error_pct,
            condition_number=self.fit.condition_number,
        )

    def estimates(self, robot: Robot) -> Estimates:
        """Friction and gravity: the joint fit's (D, mu >= 0), or the subtracted ones."""
        if self.known is not None:
            return self.known
        n, nb = robot.nq, self.regressor.n_base
        x = self.fit.parameters
        viscous = np.maximum(x[nb : nb + n], 0.0)
        coulomb = np.maximum(x[nb + n : nb + 2 * n], 0.0)
        offset = x[nb + 2 * n : nb + 3 * n]
        reg = robot.gravity_regressor()
        bodies = 10 * (robot.model.njoints - 1)
        a = reg.base_parameters(self.consistent.full[:bodies])
        return Estimates(
            FrictionModel.create(viscous, coulomb, n, self.regressor.sign_band),
            GravityModel.create(reg, a, offset),
        )

    def arm_model(self, robot: Robot, base: ArmModel | None = None) -> ArmModel:
        """An :class:`~ffn.records.ArmModel` carrying the identified dynamics.

        ``base`` (e.g. section 2.4's ``Identification.arm_model()``) keeps its servo and
        estimates; otherwise the commissioned servo and :meth:`estimates`.
        """
        dyn = replace(self.dynamics(), home=frozen(robot.home))  # the motions' centre
        if base is not None:
            return replace(base, dynamics=dyn)
        c = self.commissioning
        if c is None:
            return ArmModel(robot.servo, Timing(self.period_s), self.estimates(robot), dynamics=dyn)
        return c.arm_model(self.estimates(robot), dyn)


def bounds_for(robot: Robot, cfg: DynamicsConfig) -> tuple[np.ndarray, ExcitationBounds]:
    """The motions' center (home, inside the envelope) and bounds."""
    lower, upper = robot.lower_limits, robot.upper_limits
    span = upper - lower
    margin = np.where(np.isfinite(span), cfg.limit_margin * span, 0.0)  # a continuous joint
    lo = np.maximum(lower + margin, robot.home - cfg.envelope_rad)
    hi = np.minimum(upper - margin, robot.home + cfg.envelope_rad)
    center = np.clip(robot.home, lo + 1e-3, hi - 1e-3)
    model = robot.model
    vmax = np.asarray(model.velocityLimit, dtype=float)
    vmax = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0) * cfg.speed_fraction
    effort = np.asarray(model.effortLimit, dtype=float)
    amax = np.full(robot.nq, cfg.max_acceleration_rad_s2)
    ok = np.isfinite(effort) & (effort > 0)
    amax[ok] = np.minimum(amax[ok], cfg.acceleration_fraction * effort[ok] / robot.servo.ktau[ok])
    floor = -math.inf if robot.floor_z_m is None else robot.floor_z_m + cfg.floor_margin_m
    return center, ExcitationBounds(lo, hi, vmax, amax, floor)


def _row_weights(robot: Robot) -> np.ndarray:
    """1 / each joint's torque scale (its rated torque, else 1), so joints weigh alike."""
    effort = np.asarray(robot.model.effortLimit, dtype=float)
    return np.asarray(1.0 / np.where(np.isfinite(effort) & (effort > 0), effort, 1.0))


#: Plans already made in this process, per robot object and (settings, joint fit): the
#: planner reads only the robot's kinematics, limits, home and documented Ktau, which a
#: :class:`~ffn.robot.Robot` (frozen) keeps, so an arm identified again (the bench's draws,
#: a file's tests) reuses them. Their arrays are read-only, so that no caller can change
#: the next one's motions.
_PLAN_CACHE: weakref.WeakKeyDictionary[
    Robot, dict[tuple[DynamicsConfig, bool], tuple[PlannedExcitation, ...]]
] = weakref.WeakKeyDictionary()


def _read_only(plan: PlannedExcitation) -> PlannedExcitation:
    traj = plan.trajectory
    for array in (traj.center, traj.sine, traj.cosine, plan.peak_ratio):
        array.flags.writeable = False
    return plan


def _plans(
    robot: Robot,
    regressor: DynamicRegressor,
    cfg: DynamicsConfig,
    progress: Progress | None,
    joint: bool,
) -> list[PlannedExcitation]:
    total = cfg.fit_motions + 1
    cached = _PLAN_CACHE.setdefault(robot, {})
    key = (cfg, joint)
    if key not in cached:
        cached[key] = tuple(_read_only(p) for p in _make_plans(robot, regressor, cfg, progress))
    if progress is not None:
        progress("planning excitation", total, total)
    return list(cached[key])


def _make_plans(
    robot: Robot, regressor: DynamicRegressor, cfg: DynamicsConfig, progress: Progress | None
) -> list[PlannedExcitation]:
    center, bounds = bounds_for(robot, cfg)
    weights = _row_weights(robot)
    out = []
    total = cfg.fit_motions + 1
    for i in range(total):
        if progress is not None:
            progress("planning excitation", i, total)
        held = i == cfg.fit_motions
        out.append(
            plan_excitation(
                regressor,
                center,
                bounds,
                harmonics=cfg.heldout_harmonics if held else cfg.harmonics,
                frequency_hz=cfg.heldout_frequency_hz if held else cfg.fit_frequency_hz,
                samples=cfg.plan_samples,
                row_weights=weights,
                starts=cfg.plan_starts,
                iterations=cfg.heldout_iterations if held else cfg.plan_iterations,
                seed=cfg.seed + (100 if held else i),
            )
        )
    return out


def _run(driver: Driver, plan: PlannedExcitation, cfg: DynamicsConfig) -> Recording:
    """Move to the motion's start, rest, run it, rest: one continuous record."""
    traj = plan.trajectory
    driver.move_to(traj.center, cfg.move_speed, cfg.move_min_s)
    parts = [driver.hold(cfg.settle_s)]
    steps = max(1, math.ceil(traj.duration_s / driver.period_s - 1e-9))
    q_ref, _, _ = traj.state(driver.period_s * np.arange(1, steps + 1))
    q_ref[-1] = traj.center  # the period ends where it began
    parts.append(driver.follow(q_ref))
    parts.append(driver.hold(cfg.settle_s))
    t0 = 0.0
    ts = []
    for rec in parts:
        ts.append(rec.t + t0)
        t0 += rec.t[-1]
    return Recording(
        np.concatenate(ts),
        np.vstack([r.q for r in parts]),
        np.vstack([r.dq for r in parts]),
        np.vstack([r.qd for r in parts]),
        np.vstack([r.monitor for r in parts]),
    )


def _nominal_delay(comm: Commissioning | None, substeps: int) -> float:
    """Periods from a state sample to the reading of the torque that acted there."""
    if comm is None:
        return 0.5  # a period-mean reading, not delayed: it stands for the period's middle
    mix = float(getattr(comm, "monitor_mix", 0.0))
    centre = 0.5 if comm.monitor_sampling == "mean" else 0.5 / max(substeps, 1)
    return comm.monitor_delay + mix + centre


def _measure(
    robot: Robot,
    driver: Driver,
    plans: list[PlannedExcitation],
    regressor: DynamicRegressor,
    cfg: DynamicsConfig,
    known: Estimates | None,
    progress: Progress | None,
) -> list[FilteredMotion]:
    """Run every planned motion, then return home; each record as regression data."""
    motions = []
    for i, plan in enumerate(plans):
        if progress is not None:
            progress("excitation", i, len(plans))
        rec = _run(driver, plan, cfg)
        motions.append(
            filter_motion(
                rec.q,
                rec.monitor * robot.servo.monitor_scale,
                driver.period_s,
                regressor,
                cutoff_hz=cfg.cutoff_hz,
                differentiation_cutoff_hz=cfg.differentiation_cutoff_hz,
                decimation=cfg.decimation,
                edge_s=cfg.edge_s,
                min_speed=cfg.min_speed_rad_s,
                known=known,
            )
        )
    if progress is not None:
        progress("excitation", len(plans), len(plans))
    driver.move_to(robot.home, cfg.move_speed, cfg.move_min_s)
    return motions


def identify_dynamics(
    robot: Robot,
    arm: RobotInterface,
    *,
    config: DynamicsConfig | None = None,
    estimates: Estimates | None = None,
    commissioning: bool | CommissionConfig | Commissioning = True,
    progress: Progress | None = None,
) -> DynamicIdentification:
    """Identify the arm's inertial base parameters through ``arm`` (module docstring).

    Args:
        robot: the arm's kinematics, limits, home and servo documentation (its masses and
            inertias are never read).
        arm: the arm, at rest.
        config: the experiment's settings.
        estimates: friction and gravity to subtract (section 2.4's); None fits them jointly.
        commissioning: True to commission the servo first, a
            :class:`~ffn.ident.Commissioning` already measured, its settings, or False (then
            the monitor is taken as a period mean, not delayed).
        progress: called as progress(stage, done, total).

    """
    cfg = DynamicsConfig() if config is None else config
    start = time.perf_counter()
    comm: Commissioning | None = None
    if isinstance(commissioning, Commissioning):
        comm = commissioning
    elif commissioning is not False:
        settings = None if commissioning is True else commissioning
        comm = commission(robot, arm, config=settings, progress=progress)
    joint = estimates is None
    regressor = DynamicRegressor.from_model(
        robot.model, gravity=joint, friction=joint, offset=joint
    )
    plans = _plans(robot, regressor, cfg, progress, joint)
    driver = Driver(arm, robot.lower_limits, robot.upper_limits)
    motions = _measure(robot, driver, plans, regressor, cfg, estimates, progress)
    period = driver.period_s
    substeps = comm.timing.substeps if comm is not None else Timing().substeps
    fit = fit_parameters(
        motions[:-1],
        regressor,
        _row_weights(robot),
        nominal_delay=_nominal_delay(comm, substeps),
        delay_range=cfg.delay_range_periods,
        delay_step=cfg.delay_step_periods,
        cutoff_hz=cfg.cutoff_hz,
        sample_rate_hz=1.0 / (period * cfg.decimation),
    )
    nb = regressor.n_base
    consistent = consistent_parameters(
        regressor, fit.parameters[:nb], fit.covariance[:nb, :nb], seed=cfg.seed
    )
    postures = sample_postures(robot.lower_limits, robot.upper_limits, cfg.pd_postures, cfg.seed)
    ls_eig = float(min_eigenvalues(regressor, fit.parameters[:nb], postures).min())
    c_eig = float(min_eigenvalues(regressor, consistent.beta, postures).min())
    x_consistent = np.array(fit.parameters)
    x_consistent[:nb] = consistent.beta
    heldout = predict(motions[-1], fit, x_consistent)
    heldout_ls = predict(motions[-1], fit, fit.parameters)
    return DynamicIdentification(
        robot=robot.name,
        regressor=regressor,
        mode="joint" if joint else "subtract",
        fit=fit,
        consistent=consistent,
        ls_min_eigenvalue=ls_eig,
        consistent_min_eigenvalue=c_eig,
        plans=tuple(plans),
        heldout=heldout,
        heldout_ls=heldout_ls,
        commissioning=comm,
        known=estimates,
        simulated_s=driver.elapsed_s + (0.0 if comm is None else comm.simulated_s),
        wall_s=time.perf_counter() - start,
        period_s=period,
    )
