"""Modes of the cell: position mode and forcefree mode, switched without a bump.

:class:`ModeController` meets the :class:`~ffn.control.law.Law` protocol, so the one loop
(:func:`ffn.runtime.run`) runs it unchanged. It holds a forcefree law and a position source
and, each period, asks the schedule which is active:

- in **position mode** it holds the posture where the mode began (or follows a joint
  trajectory) while the law keeps watching: the law steps on every reading and is told the
  reference actually sent (``amend``), so that its estimate of the servo's state (its
  integrator in particular) is current when forcefree mode begins;
- in **forcefree mode** the law's reference is sent, on the selected joints only; the others
  are held where they were when the mode began.

Switching position -> forcefree continues from the law's tracked state (no reset), and
forcefree -> position holds the last reference sent, so neither switch jumps the reference.
What is left at a switch into forcefree mode is the torque the estimates get wrong: the law
asks the servo for its estimated gravity where the servo holds the true one (6 encoder steps
of a 20-bit encoder behind a 100:1 gear on the MK3S with identified estimates). ``blend_s``
hands the reference over gradually: after a switch, the reference sent is the old mode's
(which goes on: its trajectory, or the law's proposal) and the new mode's, mixed with a
weight on the new one that grows from 0 to 1 over ``blend_s`` along a smoothstep,
3 s^2 - 2 s^3 (a cross-fade without a kink at either end: a linear weight left 7-11 encoder
steps in the reference's second difference where the fade starts and ends, on the UR5 and
the Z1 switching into forcefree mode at 0.1 rad/s; docs/safety.md).

The coefficients of eq. (6) change online through :meth:`ModeController.set_coefficients`
(or a ``coefficients`` schedule): linearly in (1/cf, cd, cg) over a ramp, so that the law's
target torque, linear in (1/cf - 1, cd, cg), moves linearly in time instead of jumping.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from ffn._validate import scalar
from ffn.control.law import Law, Needs
from ffn.errors import ParameterError

__all__ = [
    "FORCEFREE",
    "MODES",
    "POSITION",
    "Coefficients",
    "LawWrapper",
    "ModeController",
    "Schedule",
]

POSITION = "position"
FORCEFREE = "forcefree"
#: The modes a schedule may name.
MODES = (POSITION, FORCEFREE)
#: Which mode is active at time t [s] (the run's clock).
Schedule = Callable[[float], str]
#: (cf, cd, cg) of eq. (6).
Coefficients = tuple[float, float, float]


def _schedule(spec: Schedule | Sequence[tuple[float, str]]) -> Schedule:
    """A schedule from switch times: [(t0, mode0), (t1, mode1), ...], t ascending."""
    if callable(spec):
        return spec
    switches = [(float(t), str(m)) for t, m in spec]
    if not switches:
        raise ParameterError("a mode schedule needs at least one (time, mode)")
    for t, mode in switches:
        if mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r}; known: {', '.join(MODES)}")
        if not np.isfinite(t):
            raise ParameterError(f"mode switch times must be finite, got {t}")
    times = [t for t, _ in switches]
    if times != sorted(times):
        raise ParameterError(f"mode switch times must ascend, got {times}")

    def active(t: float) -> str:
        mode = switches[0][1]
        for start, name in switches:
            if t + 1e-12 >= start:
                mode = name
        return mode

    return active


class LawWrapper:
    """What a layer around a law passes through: needs, cf, coefficients, the estimate.

    The mode controller, :class:`~ffn.runtime.rest.RestHold` and
    :class:`~ffn.runtime.selection.CartesianSelection` wrap a law and meet the Law protocol
    themselves, so they stack (a selection inside a mode controller, a rest hold inside a
    selection). A subclass sets ``law``, ``n`` and ``period_s`` and implements ``reset`` and
    ``step``.
    """

    law: Law
    n: int
    period_s: float

    @property
    def needs(self) -> Needs:
        """What the wrapped law needs."""
        return self.law.needs

    @property
    def cf_realised(self) -> float:
        """The wrapped law's (it follows a coefficient change)."""
        return self.law.cf_realised

    @property
    def start_steps(self) -> int:
        """The wrapped law's start averaging [periods] (0 if it has none)."""
        return int(getattr(self.law, "start_steps", 0))

    @property
    def cf(self) -> float:
        """The wrapped law's cf."""
        return float(self.law.cf)  # type: ignore[attr-defined]

    @property
    def cd(self) -> float:
        """The wrapped law's cd."""
        return float(self.law.cd)  # type: ignore[attr-defined]

    @property
    def cg(self) -> float:
        """The wrapped law's cg."""
        return float(self.law.cg)  # type: ignore[attr-defined]

    def set_coefficients(self, cf: float, cd: float, cg: float) -> None:
        """The wrapped law's coefficients, at once (ParameterError if it cannot)."""
        setter = getattr(self.law, "set_coefficients", None)
        if not callable(setter):
            raise ParameterError(f"law {self.law.name!r} cannot change its coefficients online")
        setter(cf, cd, cg)

    def external_torque_estimate(self) -> np.ndarray:
        """The wrapped law's model-free external-torque estimate [N·m]."""
        return np.asarray(self.law.external_torque_estimate())  # type: ignore[attr-defined]

    def amend(self, qd_sent: np.ndarray) -> None:
        """A guard changed the reference: the wrapped law follows it."""
        amend = getattr(self.law, "amend", None)
        if amend is not None:
            amend(qd_sent)


@dataclass(frozen=True, eq=False)
class _Segment:
    """One stretch of a mode: the mode, the posture held in it, when it began."""

    mode: str
    hold: np.ndarray
    start_s: float
    start_k: int


class _Ramp:
    """The coefficients moving linearly in (1/cf, cd, cg) from ``start`` to ``end``."""

    def __init__(self, start: Coefficients, end: Coefficients, steps: int) -> None:
        self._start = np.array([1.0 / start[0], start[1], start[2]])
        self._end = np.array([1.0 / end[0], end[1], end[2]])
        self._steps = max(1, steps)
        self._k = 0

    def next(self) -> tuple[Coefficients, bool]:
        """The coefficients of the coming step, and whether the ramp is done."""
        self._k += 1
        s = min(1.0, self._k / self._steps)
        inv_cf, cd, cg = self._start + s * (self._end - self._start)
        return (1.0 / float(inv_cf), float(cd), float(cg)), s >= 1.0


class ModeController(LawWrapper):
    """A forcefree law and a position mode, switched on a schedule, as one Law.

    Args:
        law: the forcefree law (it sees every reading in both modes).
        schedule: ``[(t, mode), ...]`` with modes from :data:`MODES`, or a callable of
            the run's time [s] returning the active mode.
        joints: the joints that are free in forcefree mode (indices); the others are held
            where they were when forcefree mode began. None: all.
        trajectory: for position mode, a callable of the time since the mode began [s]
            returning the reference [rad]; None holds the posture.
        blend_s: after each switch, the old mode's reference fades into the new mode's over
            this time [s] (module docstring); 0: at once.
        coefficients: ``[(t, (cf, cd, cg)), ...]``: from time t [s] on, the law's
            coefficients move to (cf, cd, cg) over ``ramp_s`` (:meth:`set_coefficients`).
        ramp_s: the ramp of a scheduled coefficient change [s].

    """

    name: ClassVar[str] = "modes"
    description: ClassVar[str] = "a forcefree law with a position mode, switched without a bump"

    def __init__(
        self,
        law: Law,
        schedule: Schedule | Sequence[tuple[float, str]],
        *,
        joints: Sequence[int] | None = None,
        trajectory: Callable[[float], npt.ArrayLike] | None = None,
        blend_s: float = 0.0,
        coefficients: Sequence[tuple[float, Coefficients]] = (),
        ramp_s: float = 0.0,
    ) -> None:
        self.law = law
        self.n = law.n
        self._active = _schedule(schedule)
        self._free = np.ones(self.n, dtype=bool)
        if joints is not None:
            self._free[:] = False
            for j in joints:
                if not isinstance(j, int | np.integer) or not 0 <= int(j) < self.n:
                    raise ParameterError(f"joints must be indices 0..{self.n - 1}, got {j!r}")
                self._free[int(j)] = True
        self._trajectory = trajectory
        self.period_s = float(getattr(law, "period_s", 1e-3))
        self._blend_steps = round(scalar("blend_s", blend_s, nonnegative=True) / self.period_s)
        self._ramp_s = scalar("ramp_s", ramp_s, nonnegative=True)
        self._changes = sorted((float(t), tuple(c)) for t, c in coefficients)
        self._initial = _coefficients_of(law) if self._changes else None
        self.reset()

    @property
    def mode(self) -> str:
        """The mode of the last step."""
        return self._mode

    def reset(self) -> None:
        """Start over: the law forgets, the clock restarts at 0, scheduled changes undone."""
        if getattr(self, "_initial", None) is not None:
            _set(self.law, self._initial)  # type: ignore[arg-type]
        self.law.reset()
        self._k = 0
        self._mode = ""
        self._segment: _Segment | None = None
        self._previous: _Segment | None = None
        self._last: np.ndarray | None = None
        self._ramp: _Ramp | None = None
        self._pending = list(self._changes)
        #: (time [s], mode) of every switch, the first included.
        self.switches: list[tuple[float, str]] = []

    def set_coefficients(self, cf: float, cd: float, cg: float, ramp_s: float = 0.0) -> None:
        """Move the law's coefficients to (cf, cd, cg) over ``ramp_s`` [s], from the next step.

        Linear in (1/cf, cd, cg), so the law's target torque moves linearly in time. The law
        needs ``set_coefficients`` (:meth:`ffn.control.law.LawBase.set_coefficients`).
        """
        start = _coefficients_of(self.law)
        end = (float(cf), float(cd), float(cg))
        steps = round(scalar("ramp_s", ramp_s, nonnegative=True) / self.period_s)
        self._ramp = _Ramp(start, end, steps)

    def step(self, q: npt.ArrayLike, dq: npt.ArrayLike, tau_monitor: npt.ArrayLike) -> np.ndarray:
        """The reference of the active mode; the law steps in either mode."""
        t = self._k * self.period_s
        self._coefficients_now(t)
        proposed = self.law.step(q, dq, tau_monitor)
        mode = self._active(t)
        if mode not in MODES:
            raise ParameterError(f"the schedule returned {mode!r}; known: {', '.join(MODES)}")
        if mode != self._mode:  # a switch: hold where the reference is
            hold = np.array(self._last if self._last is not None else q, dtype=float)
            self._previous = self._segment if self._last is not None else None
            self._segment = _Segment(mode, hold, t, self._k)
            self._mode = mode
            self.switches.append((t, mode))
        assert self._segment is not None
        qd = self._reference(self._segment, t, proposed)
        into = self._k - self._segment.start_k + 1
        if self._previous is not None and into < self._blend_steps:
            s = into / self._blend_steps
            beta = s * s * (3.0 - 2.0 * s)  # smoothstep: no kink where the fade starts or ends
            qd = qd * beta + (1.0 - beta) * self._reference(self._previous, t, proposed)
        amend = getattr(self.law, "amend", None)
        if amend is not None and not np.array_equal(qd, proposed):
            amend(qd)
        self._last = qd
        self._k += 1
        return qd

    def _reference(self, segment: _Segment, t: float, proposed: np.ndarray) -> np.ndarray:
        """What ``segment``'s mode sends at ``t``, the law having proposed ``proposed``."""
        if segment.mode == FORCEFREE:
            return np.where(self._free, proposed, segment.hold)
        if self._trajectory is not None:
            return np.asarray(self._trajectory(t - segment.start_s), dtype=float) + 0.0
        return segment.hold.copy()

    def amend(self, qd_sent: np.ndarray) -> None:
        """A guard changed the reference: the law and the held posture follow it."""
        super().amend(qd_sent)
        self._last = np.array(qd_sent, dtype=float)

    def _coefficients_now(self, t: float) -> None:
        """Start a scheduled change that is due, and move a ramp on by one step."""
        while self._pending and t + 1e-12 >= self._pending[0][0]:
            _, (cf, cd, cg) = self._pending.pop(0)
            self.set_coefficients(cf, cd, cg, self._ramp_s)
        if self._ramp is not None:
            now, done = self._ramp.next()
            _set(self.law, now)
            if done:
                self._ramp = None


def _coefficients_of(law: Law) -> Coefficients:
    """The law's (cf, cd, cg); ParameterError if it cannot change them online."""
    if not callable(getattr(law, "set_coefficients", None)) or not hasattr(law, "cf"):
        raise ParameterError(f"law {law.name!r} cannot change its coefficients online")
    return (float(law.cf), float(law.cd), float(law.cg))  # type: ignore[attr-defined]


def _set(law: Law, coefficients: Coefficients) -> None:
    law.set_coefficients(*coefficients)  # type: ignore[attr-defined]
