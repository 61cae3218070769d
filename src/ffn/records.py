"""Records both sides may hold: what a controller runs on, and what a run produced.

:class:`Estimates` is what a controller knows of its arm (friction and gravity estimates);
:class:`Trajectory` is what a closed-loop run recorded, with its :class:`Trip` if it ended
early and the :class:`Event` list of every intervention. Neither depends on the simulator:
a run on a real arm produces the same records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel
from ffn.models.servo import ServoGains
from ffn.timing import Timing

__all__ = ["ArmModel", "Estimates", "Event", "Trajectory", "Trip"]


@dataclass(frozen=True, eq=False)
class Estimates:
    """The friction and gravity estimates a controller runs on.

    Attributes:
        friction: the friction estimate of eq. (3) [SI].
        gravity: the gravity estimate of eq. (10), with the T of eq. (11) when it has one.

    """

    friction: FrictionModel
    gravity: GravityModel


@dataclass(frozen=True, eq=False)
class ArmModel:
    """Everything a model-free law may know of one arm, as identification measured it.

    Attributes:
        servo: the servo's gains (commissioned where measured, else documented).
        timing: controller and servo periods, and what a monitor reading holds.
        estimates: friction and gravity estimates.
        reference_delay: controller periods between writing a reference and the servo
            using it (the interface's transport delay).
        monitor_delay: controller periods between a servo period and the reading of it.
        monitor_mix: the share of the period before in a reading, in [0, 1) (a reading
            that lags by a fraction of a period).
        velocity_filter_s: the drive's velocity filter [s] (0: none).
        noise_sigma: the monitor's noise at rest, per joint [monitor unit].
        source: where the servo values come from (``"commissioned"`` or ``"documented"``).
        reference_delay_samples: servo samples of reference delay beyond the whole
            periods (a reference that arrives part of the way into a period).
        monitor_delay_samples: servo samples of monitor delay beyond the whole periods
            (a last-sample reading that holds an earlier sample of its period).
        dynamics: the identified inertial parameters
            (:class:`~ffn.ident.dynamics_params.IdentifiedDynamics`), or None.

    """

    servo: ServoGains
    timing: Timing
    estimates: Estimates
    reference_delay: int = 0
    monitor_delay: int = 0
    noise_sigma: np.ndarray | None = None
    source: str = "documented"
    monitor_mix: float = 0.0
    velocity_filter_s: float = 0.0
    dynamics: Any | None = None
    reference_delay_samples: int = 0
    monitor_delay_samples: int = 0


@dataclass(frozen=True)
class Trip:
    """Why a run ended early: the rule, the joint, the value and the limit it crossed.

    Attributes:
        time_s: when [s], on the run's clock.
        rule: which rule tripped (``"following error"``, ``"joint range"``,
            ``"non-finite state"``, ``"non-finite monitor"``, ``"law fault"``, ...).
        joint: the joint's index, or None when the rule is not a joint's.
        value: the offending value (rad, rad/s or the reading), or None.
        limit: the limit it crossed, or None.
        detail: a sentence for people, e.g. a law's own error message.

    """

    time_s: float
    rule: str
    joint: int | None = None
    value: float | None = None
    limit: float | None = None
    detail: str = ""

    @property
    def reason(self) -> str:
        """One line: the rule, the joint, the value against its limit, the detail."""
        parts = [self.rule]
        if self.joint is not None:
            parts.append(f"joint {self.joint + 1}")
        if self.value is not None:
            cell = f"{self.value:.4g}"
            if self.limit is not None:
                cell += f" (limit {self.limit:.4g})"
            parts.append(cell)
        text = ", ".join(parts)
        return f"{text}: {self.detail}" if self.detail else text

    def as_dict(self) -> dict[str, Any]:
        """The JSON record (None for what does not apply; non-finite values as strings)."""
        return {
            "time_s": self.time_s,
            "rule": self.rule,
            "joint": self.joint,
            "value": _json_number(self.value),
            "limit": _json_number(self.limit),
            "detail": self.detail,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Event:
    """One intervention of a supervisor during a run (a cap, a wall, a hold, a switch).

    Attributes:
        time_s: when [s].
        rule: the rule that acted.
        joint: the joint, or None.
        value: the value that made it act, or None.
        limit: the limit, or None.
        action: what it did (``"clamped"``, ``"held"``, ...).

    """

    time_s: float
    rule: str
    joint: int | None = None
    value: float | None = None
    limit: float | None = None
    action: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The JSON record."""
        return {
            "time_s": self.time_s,
            "rule": self.rule,
            "joint": self.joint,
            "value": _json_number(self.value),
            "limit": _json_number(self.limit),
            "action": self.action,
        }


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of one run at the controller period.

    Attributes:
        t: time [s], shape (N,).
        q: joint positions [rad], (N, n).
        dq: joint velocities [rad/s], (N, n).
        qd: position references written [rad], (N, n) (the ideal twin: equal to q).
        tau_monitor: torque monitor readings [monitor unit], (N, n) (ideal twin: zeros).
        force: external force [N], world frame, (N, 3): what a force probe reported
            (a simulation knows it; zeros where nothing measured it).
        tip: tip position [m], world frame, (N, 3), from the kinematics.
        trip: why the run ended early, or None if it ran its whole duration.
        events: every supervisor intervention, in time order.

    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    tau_monitor: np.ndarray
    force: np.ndarray
    tip: np.ndarray
    trip: Trip | None = None
    events: tuple[Event, ...] = ()

    @property
    def stable(self) -> bool:
        """False when the run tripped."""
        return self.trip is None

    def after(self, t0: float) -> Trajectory:
        """The part from ``t0`` [s] on, its clock restarted at 0 there (trip and events too).

        A trip before ``t0`` keeps only the sample where it tripped.
        """
        k = int(np.searchsorted(self.t, t0 - 1e-9))
        k = min(k, max(self.t.shape[0] - 1, 0))
        trip = None if self.trip is None else replace(self.trip, time_s=self.trip.time_s - t0)
        events = tuple(replace(e, time_s=e.time_s - t0) for e in self.events)
        return Trajectory(
            t=self.t[k:] - t0,
            q=self.q[k:],
            dq=self.dq[k:],
            qd=self.qd[k:],
            tau_monitor=self.tau_monitor[k:],
            force=self.force[k:],
            tip=self.tip[k:],
            trip=trip,
            events=events,
        )

    @property
    def trip_time_s(self) -> float | None:
        """When it tripped [s], or None."""
        return None if self.trip is None else self.trip.time_s

    @property
    def trip_reason(self) -> str:
        """Why it tripped (rule, joint, value, limit), or ""."""
        return "" if self.trip is None else self.trip.reason


def _json_number(x: float | None) -> float | str | None:
    if x is None:
        return None
    return float(x) if math.isfinite(x) else str(x)
