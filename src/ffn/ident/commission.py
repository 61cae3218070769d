"""Commissioning: measure on the arm what a servo-predicting law depends on.

A law that shapes the servo's torque (``law="faithful"``) predicts the servo from its
documentation: its gains, its integral time, when a reference takes effect and what a
monitor reading holds. A real arm matches its documentation only so far (a torque constant
within +-10 %, gains retuned in the field, an interface that adds a cycle of delay), so this
module measures them through :class:`~ffn.interface.RobotInterface` only, before section 2.4:

1. **Rest.** The reference held at home: the monitor's noise, per joint.
2. **Excitation.** Small random reference steps on every joint at once (independent
   sequences), so that the following error and the velocity are both rich.
3. **Fit.** The servo of Fig. 1 is a per-joint torque law, tau_s = K (Kp e - dq + z) with
   z' = (Kp e - dq) / Ti and K = Ktau Kv, whatever the arm's dynamics: a regression of the
   monitor on the measured e = qd - q and dq, independent of masses and friction. It is fitted
   for every hypothesis of reference delay (0 to :data:`MAX_REFERENCE_DELAY` periods), monitor
   delay (0 or 1 period) and monitor sampling (period mean or last servo sample); the
   hypothesis with the smallest residual is the arm's.

Only Ktau Kv is observable from the torque law; the servo's nominal inertia Ktau keeps its
documented value and Kv is reported as K / Ktau (docs/commissioning.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ffn.errors import ParameterError
from ffn.ident.delay_fit import fit_reference_delay
from ffn.ident.motion import Driver, Recording
from ffn.ident.servo_fit import (
    MAX_REFERENCE_DELAY,
    PREFILTER_HZ,
    Hypothesis,
    ServoFit,
    check_prefilter,
    fit_hypothesis,
    fit_servo,
    rank,
)
from ffn.ident.servo_samples import filtered_means, fit_velocity_filter, period_means
from ffn.interface import RobotInterface
from ffn.models.servo import ServoGains
from ffn.records import ArmModel, Estimates
from ffn.robot import Robot
from ffn.timing import Timing

__all__ = [
    "MAX_REFERENCE_DELAY",
    "CommissionConfig",
    "Commissioning",
    "Hypothesis",
    "ServoFit",
    "commission",
    "fit_servo",
]

#: Step of a joint's reference, in units of the monitor's noise at rest over Ktau Kv Kp
#: (the torque a unit following error costs). Chosen: 20, so that each step's torque stands
#: 20 noise deviations above the noise; capped by ``CommissionConfig.step_max_rad``.
STEP_NOISE_RATIO = 20.0


Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class CommissionConfig:
    """The experiment's settings; each value is chosen, for the reason beside it."""

    #: Rest before and during the noise measurement [s]: 0.5 s gives 500 readings at 1 ms,
    #: a standard deviation known to 3 %.
    rest_s: float = 0.5
    #: Excitation length [s]: about 20 steps per joint at the hold times below, several
    #: integral times' worth of data for Ti (0.5 s on the registry's arms).
    excitation_s: float = 3.0
    #: Step size of the reference [rad]: 3 mrad (0.17 deg) keeps the servo torque of a step
    #: to about 1 % of Ktau Kv Kp on every registry joint, far inside any limit, and the
    #: following error far above encoder resolution (about 1e-5 rad for 19 bits at the
    #: joint).
    step_rad: float = 3e-3
    #: Largest step where the monitor is noisy [rad] (chosen: 30 mrad, 1.7 deg, still a
    #: small motion around home).
    step_max_rad: float = 3e-2
    #: Shortest and longest hold of a step [s]: the P loop's time constant is 1/Kp = 40 ms;
    #: holds of 40-160 ms see both the transient and the settled servo.
    hold_min_s: float = 0.04
    hold_max_s: float = 0.16
    #: Seed of the step sequences.
    seed: int = 1
    #: Corner of the low-pass the gains are fitted through [Hz]; 0: none
    #: (:data:`ffn.ident.servo_fit.PREFILTER_HZ`, where the choice is explained).
    prefilter_hz: float = PREFILTER_HZ


@dataclass(frozen=True, eq=False)
class Commissioning:
    """What commissioning measured.

    Attributes:
        documented: the servo's documentation as given.
        servo: the commissioned servo (K, Kp, Ti measured; Ktau documented; Kv = K / Ktau).
        fits: the fit of each joint under the chosen hypothesis.
        reference_delay: periods of reference transport delay.
        monitor_delay: periods of monitor delay.
        monitor_sampling: what a reading holds.
        hypotheses: every hypothesis tried, best first.
        noise_sigma: the monitor's noise at rest, per joint [monitor unit].
        timing: the controller period measured (the arm's) with the servo period from the
            documentation and the sampling found.
        simulated_s: seconds of arm motion the experiments took.
        recording: the excitation as recorded.
        monitor_mix: the share of the period before in a reading (:class:`Hypothesis`).
        velocity_filter_s: the drive's velocity filter [s] (0: none found).
        reference_delay_samples: servo samples of reference delay beyond the whole periods.
        monitor_delay_samples: servo samples of monitor delay beyond the whole periods
            (a last-sample reading).

    """

    documented: ServoGains
    servo: ServoGains
    fits: tuple[ServoFit, ...]
    reference_delay: int
    monitor_delay: int
    monitor_sampling: str
    hypotheses: tuple[Hypothesis, ...]
    noise_sigma: np.ndarray
    timing: Timing
    simulated_s: float = 0.0
    recording: Recording | None = field(default=None, repr=False)
    monitor_mix: float = 0.0
    velocity_filter_s: float = 0.0
    reference_delay_samples: int = 0
    monitor_delay_samples: int = 0

    def arm_model(self, estimates: Estimates, dynamics: Any | None = None) -> ArmModel:
        """What a law may know of the arm: these servo values with ``estimates``."""
        return ArmModel(
            self.servo,
            self.timing,
            estimates,
            self.reference_delay,
            self.monitor_delay,
            self.noise_sigma,
            "commissioned",
            self.monitor_mix,
            self.velocity_filter_s,
            dynamics,
            self.reference_delay_samples,
            self.monitor_delay_samples,
        )

    def summary(self) -> dict[str, object]:
        """The JSON record: measured values with their standard errors, beside the documented."""
        doc, srv = self.documented, self.servo
        return {
            "reference_delay_periods": self.reference_delay,
            "reference_delay_samples": self.reference_delay_samples,
            "monitor_delay_periods": self.monitor_delay,
            "monitor_delay_samples": self.monitor_delay_samples,
            "monitor_sampling": self.monitor_sampling,
            "monitor_mix": self.monitor_mix,
            "velocity_filter_s": self.velocity_filter_s,
            "kp": srv.kp.tolist(),
            "kp_std": [f.std[1] for f in self.fits],
            "kv": srv.kv.tolist(),
            "kv_std": [f.std[0] / k for f, k in zip(self.fits, doc.ktau, strict=True)],
            "ti": srv.ti.tolist(),
            "ti_std": [f.std[2] for f in self.fits],
            "ktau": srv.ktau.tolist(),
            "ktau_source": "documented (only Ktau Kv is observable from the torque law)",
            "documented": {"kp": doc.kp.tolist(), "kv": doc.kv.tolist(), "ti": doc.ti.tolist()},
            "residual_pct": [100.0 * f.residual_rms / f.torque_rms for f in self.fits],
            "noise_sigma": self.noise_sigma.tolist(),
            "hypotheses": [
                {
                    "reference_delay": h.reference_delay,
                    "reference_delay_samples": h.reference_delay_samples,
                    "monitor_delay": h.monitor_delay,
                    "monitor_delay_samples": h.monitor_delay_samples,
                    "monitor_sampling": h.monitor_sampling,
                    "monitor_mix": h.monitor_mix,
                    "residual": h.residual,
                }
                for h in self.hypotheses[:6]
            ],
        }


def _excitation(
    robot: Robot, cfg: CommissionConfig, period_s: float, steps_rad: np.ndarray
) -> np.ndarray:
    """Reference offsets from home: independent random steps per joint, (N, n) [rad]."""
    rng = np.random.default_rng(cfg.seed)
    n_steps = math.ceil(cfg.excitation_s / period_s)
    n = robot.nq
    out = np.zeros((n_steps, n))
    lo, hi = (max(1, round(s / period_s)) for s in (cfg.hold_min_s, cfg.hold_max_s))
    for j in range(n):
        k, level = 0, 0.0
        while k < n_steps:
            hold = int(rng.integers(lo, hi + 1))
            out[k : k + hold, j] = level
            k += hold
            level = float(steps_rad[j]) * float(rng.choice((-1.0, 0.0, 1.0)))
    return out


def _gains(fits: list[ServoFit], documented: ServoGains, best: Hypothesis) -> ServoGains:
    """The commissioned servo: fitted K, Kp, Ti; the documented Ktau (Kv = K / Ktau)."""
    if not all(f.gain > 0 and f.kp > 0 and math.isfinite(f.ti) and f.ti > 0 for f in fits):
        raise ParameterError(
            f"commissioning found no positive servo gains (best fit {best}); the arm did not "
            "respond like a P-PI servo"
        )
    gain = np.array([f.gain for f in fits])
    return ServoGains.create(
        [f.kp for f in fits],
        gain / documented.ktau,
        documented.ktau,
        [f.ti for f in fits],
        documented.monitor_scale,
        documented.n,
    )


def _ranked(
    rec: Recording, documented: ServoGains, timing: Timing
) -> tuple[float, list[tuple[float, Hypothesis]], tuple[np.ndarray, ...]]:
    """The velocity filter, then the hypotheses at the reference delay the positions show.

    Where the positions do not resolve it (``DelayFit.resolved``), every whole delay is
    ranked by the torque fit, as before ffn.ident.delay_fit.
    """
    velocity_filter = fit_velocity_filter(rec, timing)
    means = (
        period_means(rec, timing.controller_period_s, timing.substeps)
        if velocity_filter == 0.0
        else filtered_means(rec, timing, velocity_filter)
    )
    delay = fit_reference_delay(
        rec, documented, timing, velocity_filter, MAX_REFERENCE_DELAY * timing.substeps
    )
    reference = (delay.periods, delay.part) if delay.resolved else None
    return velocity_filter, *rank(rec, means, documented, timing, reference)


def commission(
    robot: Robot,
    arm: RobotInterface,
    *,
    servo_period_s: float | None = None,
    config: CommissionConfig | None = None,
    progress: Progress | None = None,
) -> Commissioning:
    """Measure the servo's gains, delays, monitor sampling and noise on ``arm`` (at rest).

    Args:
        robot: the arm's kinematics, limits, home and servo documentation.
        arm: the arm, at rest; it is left holding its starting posture.
        servo_period_s: the servo's period from its documentation (default: the
            :class:`~ffn.timing.Timing` default).
        config: the experiment's settings.
        progress: called as progress(stage, done, total).

    Raises:
        ParameterError: a prefilter corner out of range (before the arm moves), or no
            positive servo gains found.

    """
    cfg = CommissionConfig() if config is None else config
    period = float(arm.period_s)
    timing = Timing(period, Timing().servo_period_s if servo_period_s is None else servo_period_s)
    check_prefilter(cfg.prefilter_hz, period)  # before the arm moves
    documented = robot.servo
    driver = Driver(arm, robot.lower_limits, robot.upper_limits)
    home = driver.qd.copy()
    if progress is not None:
        progress("commissioning", 0, 3)
    rest = driver.hold(cfg.rest_s)
    tail = rest.monitor[rest.monitor.shape[0] // 2 :]
    noise = np.std(tail - tail.mean(axis=0), axis=0)
    if progress is not None:
        progress("commissioning", 1, 3)
    stiffness = documented.ktau * documented.kv * documented.kp  # torque per rad of error
    noise_torque = noise * documented.monitor_scale
    steps = np.clip(STEP_NOISE_RATIO * noise_torque / stiffness, cfg.step_rad, cfg.step_max_rad)
    refs = home + _excitation(robot, cfg, period, steps)
    rec = driver._run(np.vstack([refs, np.tile(home, (round(0.2 / period), 1))]))
    if progress is not None:
        progress("commissioning", 2, 3)
    velocity_filter, ranked, data = _ranked(rec, documented, timing)
    best = ranked[0][1]
    fits = fit_hypothesis(data, documented, timing, prefilter_hz=cfg.prefilter_hz)
    servo = _gains(fits, documented, best)
    if progress is not None:
        progress("commissioning", 3, 3)
    return Commissioning(
        documented=documented,
        servo=servo,
        fits=tuple(fits),
        reference_delay=best.reference_delay,
        reference_delay_samples=best.reference_delay_samples,
        monitor_delay=best.monitor_delay,
        monitor_delay_samples=best.monitor_delay_samples,
        monitor_mix=best.monitor_mix,
        velocity_filter_s=velocity_filter,
        monitor_sampling=best.monitor_sampling,
        hypotheses=tuple(r[1] for r in ranked),
        noise_sigma=noise,
        timing=Timing(period, timing.servo_period_s, best.monitor_sampling),
        simulated_s=driver.elapsed_s,
        recording=rec,
    )
