"""Rest without drift, motion without effort: a retained stiction around a forcefree law.

At (cf, cd, cg) = (1, 0, 0) eq. (6) is a frictionless, weightless arm: whatever torque the
estimates get wrong (0.01-0.1 % of gravity when identified, 30 % when badly off) accelerates
it from rest, and nothing ever stops it. A real joint does not drift because of its static
friction: it stays put until the torque on it passes its breakaway torque. :class:`RestHold`
gives the forcefree arm that behaviour back, on the controller side only:

- **held**: the reference is held where it is (the servo holds the arm, stiffly) while the
  law keeps stepping and is told the reference sent (``amend``), so its state is current;
- **breakaway**: the law's model-free external-torque estimate
  (``external_torque_estimate()``), low-passed, minus a *tare* (what it reads at rest with
  no hand: the estimates' residual) passes the joint's breakaway torque on any joint, or a
  held joint moves faster than a moving speed (something else drives the arm: a position
  mode's trajectory, a hand through the servo): the law's reference is sent from then on
  (it continues from its tracked state, no bump);
- **rest again**: every joint slower than a rest speed and every deviation under a fraction
  of its breakaway torque (the hysteresis) for a dwell time: held again, at the reference
  sent last.

The breakaway torque of joint j is what a force of ``breakaway_n`` at the tip gives at most
on it, ``breakaway_n x max(lever_j, min_lever_m)`` with lever_j the norm of the tip's linear
Jacobian column (the distance from the joint's axis to the tip, at the hold's posture); the
floor keeps a joint whose axis passes through the tip from breaking away on noise. The tare
starts as the first period's estimate (the law starts from rest) and follows the estimate
slowly while the arm is held and quiet (it absorbs the residual's slow changes, not a hand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ffn._validate import scalar
from ffn.control.law import Law
from ffn.errors import ParameterError
from ffn.records import Event
from ffn.robot import Robot
from ffn.runtime.modes import LawWrapper

__all__ = ["RestHold", "RestHoldConfig"]


@dataclass(frozen=True)
class RestHoldConfig:
    """When a resting arm breaks away, and when a slow one is held again.

    Attributes:
        breakaway_n: the tip force whose torque breaks the hold [N]. Chosen: 2 N, a light
            touch (goal of issue 12: a breakaway below 5 N on the MK3S), far above the
            0.01-0.1 % gravity residual of identified estimates on every registry arm, and
            3 times the estimate's noise at rest on the KR 6 with the typical truth profile
            (0.055 N·m on its wrist, against 0.16 N·m). docs/safety.md measures it.
        min_lever_m: floor of the lever a joint's breakaway torque is computed with [m].
            Chosen: 0.05 m, the radius of a hand's grip on a tool flange (the torque a hand
            turning the tool gives), so a joint whose axis passes through the tip still has
            a breakaway torque.
        hold_fraction: a slow arm is held again when every deviation is below this fraction
            of its breakaway torque (hysteresis). Chosen: 0.5.
        rest_speed_rad_s: every joint slower than this counts as at rest [rad/s]. Chosen:
            0.005 rad/s (2.5 mm/s at a 0.5 m lever): slower than a hand guides; 0.01 doubled
            the fidelity cost on the KR 6's demo push at (1, 0.5, 0), where eq. (6)'s arm
            creeps to rest.
        moving_speed_rad_s: a held joint faster than this is being moved, and the hold lets
            go [rad/s]. Chosen: 0.05 rad/s, the supervisor's moving speed (well above what
            encoder noise gives at rest); a position mode's trajectory passes it, so that
            the switch to forcefree mode does not stop a moving arm.
        dwell_s: how long the arm must be at rest before it is held again [s]. Chosen:
            0.05 s, several servo time constants of the velocity loop, short against a
            hand's pause.
        filter_s: time constant of the estimate's low-pass [s]. Chosen: 1 ms, one period:
            the estimate's noise at rest is 3-30 times below the breakaway torques with the
            typical truth profile, and each period of delay holds the arm through more of a
            push (5 ms cost the KR 6's demo push nrmse 0.033 against 0.015).
        release_s: at a breakaway, the reference fades from the hold into the law's over
            this time [s] (smoothstep); 0: at once. Chosen: 0; the supervisor's acceleration
            bound spreads the release over 2-8 periods on the 6-axis arms, and a fade costs
            fidelity (the KR 6's demo push: nrmse 0.012 at once, 0.016 over 3 ms, 0.028
            over 5 ms, 0.084 over 10 ms).
        tare_s: the first tare [s]: over this time from the start (after the law's own
            start averaging, ``start_steps`` periods, where it has one) the arm is held
            whatever the estimate reads, and the tare is the low-passed estimate's mean
            over the second half of it. Chosen: 50 ms; the law's estimate settles within 20
            periods from its start (it starts from an assumed rest), by 0.15 N·m on the
            MK3S's typical truth profile; a law averaging a noisy monitor's first readings
            moves its estimate over those (a random KR 6 draw's wrist: 0.13 N·m over the
            first 0.15 s), so the tare waits for them.
        tare_time_constant_s: while held and quiet, the tare follows the estimate with this
            time constant [s]. Chosen: 1 s, slow against a hand's push (0.02-0.3 s to its
            peak), fast against the residual's drift with temperature. None: a fixed tare.
        noise_factor: a joint's breakaway torque is at least this many times the RMS of its
            low-passed estimate about the tare at rest (measured over the second half of the
            first tare, then followed with the tare's time constant while held and quiet):
            below it the hold cannot tell a hand from the arm's own noise. Chosen: 6, which
            Gaussian noise passes once in 5e8 samples (once in about 23 hours on 6 joints at
            1 kHz). A guard: of the MK3S and the KR 6 on typical, harsh and random draws 29
            and 82 it raises one breakaway torque, the KR 6's A4 on harsh (1.57 times the
            force's; docs/safety.md, "A breakaway above the noise"). 0: the force's alone.

    """

    breakaway_n: float = 2.0
    min_lever_m: float = 0.05
    hold_fraction: float = 0.5
    rest_speed_rad_s: float = 0.005
    moving_speed_rad_s: float = 0.05
    dwell_s: float = 0.05
    filter_s: float = 1e-3
    release_s: float = 0.0
    tare_s: float = 0.05
    tare_time_constant_s: float | None = 1.0
    noise_factor: float = 6.0

    def __post_init__(self) -> None:
        """Refuse a setting that cannot work: signs, the hysteresis's range."""
        scalar("breakaway_n", self.breakaway_n, positive=True)
        scalar("min_lever_m", self.min_lever_m, positive=True)
        fraction = scalar("hold_fraction", self.hold_fraction, positive=True)
        if fraction >= 1.0:
            raise ParameterError(f"hold_fraction must be in (0, 1), got {fraction}")
        rest = scalar("rest_speed_rad_s", self.rest_speed_rad_s, positive=True)
        moving = scalar("moving_speed_rad_s", self.moving_speed_rad_s, positive=True)
        if moving <= rest:
            raise ParameterError(
                f"moving_speed_rad_s must exceed rest_speed_rad_s ({rest}), got {moving}"
            )
        scalar("dwell_s", self.dwell_s, nonnegative=True)
        scalar("filter_s", self.filter_s, nonnegative=True)
        scalar("tare_s", self.tare_s, nonnegative=True)
        scalar("release_s", self.release_s, nonnegative=True)
        if self.tare_time_constant_s is not None:
            scalar("tare_time_constant_s", self.tare_time_constant_s, positive=True)
        scalar("noise_factor", self.noise_factor, nonnegative=True)


class RestHold(LawWrapper):
    """A forcefree law that holds the arm at rest until a hand breaks it away (module doc).

    Args:
        law: the forcefree law; it must have ``external_torque_estimate()`` and ``amend``
            (:class:`~ffn.control.faithful.FaithfulLaw` has both).
        robot: the arm's kinematics (the levers of the breakaway torques).
        config: thresholds and times (:class:`RestHoldConfig`).
        tip_frame: the frame the breakaway force acts at; None: the robot's tip.

    """

    name: ClassVar[str] = "rest-hold"
    description: ClassVar[str] = "a forcefree law held at rest until a hand breaks it away"

    def __init__(
        self,
        law: Law,
        robot: Robot,
        config: RestHoldConfig | None = None,
        *,
        tip_frame: str | None = None,
    ) -> None:
        for member in ("external_torque_estimate", "amend"):
            if not callable(getattr(law, member, None)):
                raise ParameterError(f"RestHold needs a law with {member}(), got {law!r}")
        if robot.nq != law.n:
            raise ParameterError(f"the robot has {robot.nq} joints, the law {law.n}")
        self.law = law
        self.robot = robot
        self.config = cfg = RestHoldConfig() if config is None else config
        self.n = law.n
        self.period_s = period = float(getattr(law, "period_s", 1e-3))
        self._frame = robot.frame_id(robot.tip_frame if tip_frame is None else tip_frame)
        self._data = robot.model.createData()
        self._alpha = 1.0 if cfg.filter_s == 0 else 1.0 - math.exp(-period / cfg.filter_s)
        tare_tc = cfg.tare_time_constant_s
        self._tare_gain = 0.0 if tare_tc is None else 1.0 - math.exp(-period / tare_tc)
        self._dwell = max(1, round(cfg.dwell_s / period))
        # the first tare starts once the law's estimate has settled from its start: a law
        # that averages its first readings (FaithfulLaw.start_steps, where commissioning
        # measured monitor noise: 200 periods at 1 ms) moves its estimate over them
        self._start_steps = int(getattr(law, "start_steps", 0))
        tare_steps = round(cfg.tare_s / period)
        self._tare_steps = self._start_steps + tare_steps
        # the tare's mean and the noise are taken over the second half of the tare proper
        self._stats_from = self._start_steps + math.ceil(tare_steps / 2)
        self._release_steps = round(cfg.release_s / period)
        self.reset()

    @property
    def held(self) -> bool:
        """Whether the last step held the arm."""
        return self._held

    @property
    def events(self) -> tuple[Event, ...]:
        """Every hold and breakaway since the last reset (rule ``"rest hold"``)."""
        return tuple(self._events)

    def reset(self) -> None:
        """Start over, held: the law forgets, the tare is taken at the first step."""
        self.law.reset()
        self._k = 0
        self._held = True
        self._hold: np.ndarray | None = None
        self._last: np.ndarray | None = None
        self._tare = np.zeros(self.n)
        self._dev = np.zeros(self.n)
        self._square = np.zeros(self.n)  # mean square of the deviation at rest [(N·m)^2]
        self._squares = 0  # samples in it during the first tare
        self._mean = np.zeros(self.n)  # ... and the low-passed estimate's mean and square
        self._mean_square = np.zeros(self.n)
        self._base = np.full(self.n, np.inf)  # the breakaway torques of the force alone
        self._threshold = np.full(self.n, np.inf)
        self._quiet = 0
        self._fade = 0
        self._events: list[Event] = []
        #: The breakaway torque per joint at the current hold [N·m].
        self.breakaway_torque = self._threshold

    def step(self, q: npt.ArrayLike, dq: npt.ArrayLike, tau_monitor: npt.ArrayLike) -> np.ndarray:
        """The held reference, or the law's once a hand has broken the hold."""
        proposed = self.law.step(q, dq, tau_monitor)
        tau = self.law.external_torque_estimate()  # type: ignore[attr-defined]
        t = self._k * self.period_s
        if self._k == 0:
            q_now = np.array(q, dtype=float)
            self._tare = np.array(tau, dtype=float)
            self._engage(t, q_now, q_now, log=False)
        elif self._k < self._tare_steps:  # the first tare: held, whatever the estimate reads
            self._tare += self._alpha * (tau - self._tare)  # the low-passed estimate
            if self._k >= self._stats_from:  # the estimate's mean and its noise
                self._squares += 1
                self._mean += (self._tare - self._mean) / self._squares
                self._mean_square += (np.square(self._tare) - self._mean_square) / self._squares
                self._square = np.maximum(self._mean_square - np.square(self._mean), 0.0)
                self._set_threshold()
        else:
            if self._k == self._tare_steps and self._squares:  # the tare: that mean
                self._dev = self._tare - self._mean
                self._tare = self._mean.copy()
            self._update(t, q, dq, tau)
        self._k += 1
        if self._held:
            assert self._hold is not None
            qd = self._hold.copy()
            self.law.amend(qd)  # type: ignore[attr-defined]
        elif self._fade < self._release_steps:  # the hand-over from the hold to the law
            assert self._hold is not None
            self._fade += 1
            s = self._fade / self._release_steps
            qd = self._hold + s * s * (3.0 - 2.0 * s) * (proposed - self._hold)
            self.law.amend(qd)  # type: ignore[attr-defined]
        else:
            qd = proposed
        self._last = qd
        return qd

    def _update(self, t: float, q: npt.ArrayLike, dq: npt.ArrayLike, tau: np.ndarray) -> None:
        """Breakaway while held, rest again while free."""
        self._dev += self._alpha * (tau - self._tare - self._dev)
        ratio = np.abs(self._dev) / self._threshold
        if self._held:
            j = int(np.argmax(ratio))
            speed = np.abs(np.asarray(dq, dtype=float))
            fast = int(np.argmax(speed))
            if ratio[j] > 1.0:
                self._release(t, j, float(self._dev[j]), float(self._threshold[j]), "breakaway")
            elif speed[fast] > self.config.moving_speed_rad_s:
                limit = self.config.moving_speed_rad_s
                self._release(t, fast, float(speed[fast]), limit, "moving")
            elif ratio[j] < self.config.hold_fraction:
                self._tare += self._tare_gain * (tau - self._tare)
                self._square += self._tare_gain * (np.square(self._dev) - self._square)
                self._set_threshold()
        elif self._at_rest(dq, ratio):
            assert self._last is not None
            self._engage(t, np.array(q, dtype=float), self._last, log=True)

    def amend(self, qd_sent: np.ndarray) -> None:
        """A guard or a mode changed the reference: the law and the hold follow it."""
        self.law.amend(qd_sent)  # type: ignore[attr-defined]
        self._last = np.array(qd_sent, dtype=float)
        if self._held:
            self._hold = self._last.copy()

    @property
    def tare(self) -> np.ndarray:
        """The estimate's reading at rest with no hand [N·m] (a copy)."""
        return self._tare.copy()

    # -- internals -----------------------------------------------------------------------

    def _at_rest(self, dq: npt.ArrayLike, ratio: np.ndarray) -> bool:
        """Count the periods the arm has been slow and quiet; True after the dwell."""
        slow = float(np.max(np.abs(dq))) < self.config.rest_speed_rad_s
        if slow and float(ratio.max()) < self.config.hold_fraction:
            self._quiet += 1
        else:
            self._quiet = 0
        return self._quiet >= self._dwell

    def _engage(self, t: float, q: np.ndarray, reference: np.ndarray, *, log: bool) -> None:
        self._held = True
        self._quiet = 0
        self._hold = np.array(reference, dtype=float)
        self._base = self.config.breakaway_n * np.maximum(self._levers(q), self.config.min_lever_m)
        self._set_threshold()
        if log:
            self._events.append(Event(t, "rest hold", action="held"))

    def _set_threshold(self) -> None:
        """The breakaway torques: the force's, and at least noise_factor x the noise's RMS."""
        noise = self.config.noise_factor * np.sqrt(self._square)
        self._threshold = np.maximum(self._base, noise)
        self.breakaway_torque = self._threshold

    def _release(self, t: float, j: int, value: float, limit: float, why: str) -> None:
        """Let go: an event with the joint, its torque [N·m] or speed [rad/s], the limit."""
        self._held = False
        self._fade = 0
        self._events.append(Event(t, "rest hold", j, value, limit, f"released ({why})"))

    def _levers(self, q: np.ndarray) -> np.ndarray:
        """Distance from each joint's axis to the tip [m]: the linear Jacobian's columns."""
        model, data = self.robot.model, self._data
        jac = pin.computeFrameJacobian(model, data, q, self._frame, pin.LOCAL_WORLD_ALIGNED)
        return np.asarray(np.linalg.norm(jac[:3], axis=0))
