"""Position-only motions for identification, driven through :class:`ffn.RobotInterface`.

An industrial arm takes nothing but a position reference, so every experiment of section 2.4
is a sequence of references written once per controller period: smooth moves between
postures, holds, and constant-velocity ramps of one joint. Each motion returns a
:class:`Recording` of what the arm reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ffn.errors import ParameterError
from ffn.interface import RobotInterface

__all__ = ["Driver", "Recording"]


@dataclass(frozen=True, eq=False)
class Recording:
    """What the arm reported during one motion, one row per controller period.

    Attributes:
        t: time since the motion started [s], shape (N,).
        q: joint positions [rad], (N, n).
        dq: joint velocities [rad/s], (N, n).
        qd: the references written [rad], (N, n).
        monitor: torque monitor readings [monitor unit], (N, n).

    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    monitor: np.ndarray

    def after(self, t0: float) -> Recording:
        """The part of the recording from ``t0`` on, with time restarted at 0."""
        m = self.t >= t0 - 1e-12
        return Recording(self.t[m] - t0, self.q[m], self.dq[m], self.qd[m], self.monitor[m])


class Driver:
    """Writes reference sequences to an arm and records its answers.

    Args:
        arm: the arm, at rest.
        lower: lowest reference allowed per joint [rad].
        upper: highest reference allowed per joint [rad].

    """

    def __init__(self, arm: RobotInterface, lower: np.ndarray, upper: np.ndarray) -> None:
        self.arm = arm
        self.period_s = float(arm.period_s)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        q, _ = arm.read_state()
        self.qd = np.array(q, dtype=float)
        #: Simulated (or real) seconds spent so far.
        self.elapsed_s = 0.0

    def _run(self, refs: np.ndarray) -> Recording:
        if np.any(refs < self.lower) or np.any(refs > self.upper):
            raise ParameterError(
                "an identification motion would leave the allowed range "
                f"[{self.lower.tolist()}, {self.upper.tolist()}]"
            )
        n_steps, n = refs.shape
        q_out, dq_out, mon = (np.empty((n_steps, n)) for _ in range(3))
        arm = self.arm
        for k in range(n_steps):
            arm.write_reference(refs[k])
            arm.wait()
            q_out[k], dq_out[k] = arm.read_state()
            mon[k] = arm.read_torque_monitor()
        self.qd = np.array(refs[-1])
        self.elapsed_s += n_steps * self.period_s
        t = self.period_s * np.arange(1, n_steps + 1)
        return Recording(t, q_out, dq_out, refs, mon)

    def _steps(self, duration_s: float) -> int:
        return max(1, math.ceil(duration_s / self.period_s - 1e-9))

    def move_to(self, target: np.ndarray, max_speed: float, min_duration_s: float) -> Recording:
        """A half-cosine move to ``target`` with peak reference speed ``max_speed`` [rad/s]."""
        start = self.qd
        delta = np.asarray(target, dtype=float) - start
        # the half-cosine profile's peak speed is (pi / 2) |delta| / duration
        duration = max(min_duration_s, 0.5 * math.pi * float(np.abs(delta).max()) / max_speed)
        n_steps = self._steps(duration)
        s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n_steps + 1) / n_steps)
        return self._run(start + np.outer(s, delta))

    def follow(self, refs: np.ndarray) -> Recording:
        """Write ``refs`` [rad], one row per controller period, (N, n)."""
        return self._run(np.asarray(refs, dtype=float))

    def hold(self, duration_s: float) -> Recording:
        """Keep the reference where it is for ``duration_s`` [s]."""
        return self._run(np.tile(self.qd, (self._steps(duration_s), 1)))

    def _cruise(self, speed: float, distance: float, accel_s: float) -> np.ndarray:
        """Positions [rad] from 0 to ``|distance|``: half-cosine ramps around a cruise."""
        if speed <= 0 or accel_s <= 0:
            raise ParameterError(f"speed and accel_s must be > 0, got {speed}, {accel_s}")
        dt = self.period_s
        n_acc = self._steps(accel_s)
        # distance covered during the two ramps: speed x accel_s (half each)
        cruise = abs(distance) / speed - n_acc * dt
        if cruise <= 0:
            raise ParameterError(
                f"distance {distance} rad is too short for {speed} rad/s with {accel_s} s ramps"
            )
        n_cruise = self._steps(cruise)
        up = 0.5 - 0.5 * np.cos(np.pi * (np.arange(n_acc) + 0.5) / n_acc)
        profile = np.concatenate([up, np.ones(n_cruise), up[::-1]]) * speed
        pos = np.cumsum(profile) * dt
        pos *= abs(distance) / pos[-1]  # land exactly on the end point
        return pos

    def ramp(self, joint: int, speed: float, distance: float, accel_s: float) -> Recording:
        """Move one joint by ``distance`` [rad] at constant ``speed`` [rad/s].

        The reference speed rises and falls along half-cosines of ``accel_s`` seconds; the
        other joints hold. The sign of ``distance`` gives the direction.
        """
        pos = self._cruise(speed, distance, accel_s)
        refs = np.tile(self.qd, (pos.shape[0], 1))
        refs[:, joint] += math.copysign(1.0, distance) * pos
        return self._run(refs)

    def line(self, target: np.ndarray, speed: float, accel_s: float) -> Recording:
        """Move every joint along a straight line in joint space to ``target`` [rad].

        The same speed profile as :meth:`ramp`, ``speed`` [rad/s] being the reference speed
        of the joint that moves furthest; every joint cruises at constant speed together.
        """
        delta = np.asarray(target, dtype=float) - self.qd
        length = float(np.abs(delta).max())
        if length == 0.0:
            raise ParameterError("a line move needs a target away from the reference")
        share = self._cruise(speed, length, accel_s) / length
        return self._run(self.qd + np.outer(share, delta))

    def cruise_window(self, rec: Recording, accel_s: float, skip_s: float) -> np.ndarray:
        """Mask of a ramp's samples at constant reference speed, ``skip_s`` after it began."""
        n_acc = self._steps(accel_s)
        mask = np.zeros(rec.t.shape[0], dtype=bool)
        first = n_acc + self._steps(skip_s)
        mask[first : rec.t.shape[0] - n_acc] = True
        return mask
