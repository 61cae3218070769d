"""The faithful law's linear part for a drive that filters its encoder velocity.

A drive differentiates its encoder and low-pass filters the result; its velocity loop and the
velocity it reports (the dq a law reads) are then the filtered signal f, not the joint's
velocity v (docs/robustness.md: a 0.5 ms filter costs the unfiltered model 0.03-0.17 nrmse).
This module is :meth:`ffn.control.faithful.FaithfulLaw.linear_part` for that drive:

- the local model of each joint gains the state f, f += a (v - f) after each servo step
  (a = 1 - exp(-Ts / tf)), and the servo's loop reads f: e_v = Kp e - f;
- the joint's velocity at the last period's start v0 and the rest torque r are solved each
  period from what was measured (the position change and the filtered velocity at its end:
  two equations, two unknowns, per joint), and the velocity now follows from them;
- the mean following error the servo saw comes, as before, from the cubic through the period's
  end positions and (now reconstructed) velocities; the mean filtered velocity and integral
  state from the model.

Everything stays linear in the law's state, so the law's step is unchanged: one matrix
product plus friction and gravity evaluations.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ffn.control.servo_model import held_references, missed_torque, reanchor, rest_ahead
from ffn.models.servo import ServoGains
from ffn.timing import Timing

__all__ = ["FilteredModel"]

#: The basis of the filtered local model: e0, v0, f0, z0, r.
BASIS = 5


class FilteredModel:
    """The local model with a filtered velocity: means and end states over one period.

    Attributes (each (5, n): coefficients over (e0, v0, f0, z0, r) per joint):
        mean: ``"tau"``, ``"e"``, ``"v"``, ``"f"``, ``"z"`` over the period's servo samples.
        end: ``"e"``, ``"v"``, ``"f"``, ``"z"`` after the period.
        solve: (2, 2, n) the inverse of the system that gives (v0, r) from the measured
            position change and end filtered velocity.
        split: with ``switch`` (a reference that arrives that many servo samples into each
            period), the period with the reference stepping by delta there (means, ends
            and solve over (e0, v0, f0, z0, r, delta)) and the ends after the ``switch``
            samples before it; None without.

    """

    def __init__(self, servo: ServoGains, timing: Timing, filter_s: float, switch: int = 0) -> None:
        self._servo, self._timing = servo, timing
        self._a = 1.0 - math.exp(-timing.servo_period_s / filter_s)
        mean, end = self._segment(timing.substeps, None)
        self.mean = {name: c[:BASIS] for name, c in mean.items()}
        self.end = {name: c[:BASIS] for name, c in end.items()}
        self.solve = self._solve(self.end)
        self.split: dict[str, dict[str, np.ndarray]] | None = None
        self.split_solve: np.ndarray | None = None
        if switch:
            last_mean, last_end = self._segment(timing.substeps, switch)
            head = self._segment(switch, None)[1]
            self.split = {"mean": last_mean, "end": last_end, "head": head}
            self.split_solve = self._solve(last_end)

    def _segment(
        self, samples: int, switch: int | None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Means and ends over ``samples`` servo samples, over (e0, v0, f0, z0, r, delta)."""
        servo, dt, a = self._servo, self._timing.servo_period_s, self._a
        n = servo.n
        k = servo.ktau * servo.kv
        e, v, f, z, r = (np.zeros((BASIS + 1, n)) for _ in range(BASIS))
        for i, x in enumerate((e, v, f, z, r)):
            x[i] = 1.0
        sums = {name: np.zeros((BASIS + 1, n)) for name in ("tau", "e", "v", "f", "z")}
        for j in range(samples):
            if j == switch:
                e[BASIS] += 1.0
            e_v = servo.kp * e - f
            tau = k * (e_v + z)
            for name, value in (("tau", tau), ("e", e), ("v", v), ("f", f), ("z", z)):
                sums[name] += value
            z = z + (dt / servo.ti) * e_v
            v = v + (dt / servo.ktau) * (tau + r)
            e = e - dt * v
            f = f + a * (v - f)
        mean = {name: total / max(samples, 1) for name, total in sums.items()}
        return mean, {"e": e, "v": v, "f": f, "z": z}

    @staticmethod
    def _solve(end: dict[str, np.ndarray]) -> np.ndarray:
        """(v0, r) from: q - q_prev = e0 - e_end (+ delta) and f_end, the rest known."""
        e, f = end["e"], end["f"]
        system = np.array([[-e[1], -e[4]], [f[1], f[4]]])  # (2, 2, n)
        n = e.shape[1]
        return np.stack([np.linalg.inv(system[:, :, j]) for j in range(n)], axis=-1)

    def dot(self, c: np.ndarray, x: tuple[np.ndarray, ...]) -> np.ndarray:
        """c[0] x[0] + ... + c[k] x[k], per joint, over the ``x`` given."""
        out = c[0] * x[0]
        for i in range(1, len(x)):
            out = out + c[i] * x[i]
        return out


def linear_part(law: Any, state: np.ndarray) -> np.ndarray:
    """The faithful law's linear part (the same rows) for a filtered velocity (module doc).

    ``law`` is the :class:`~ffn.control.faithful.FaithfulLaw` (its servo, period, layout,
    gains and the :class:`FilteredModel` it built).
    """
    servo, period, n, mdl = law.servo, law.period_s, law.n, law.filtered
    lay = law._layout
    rows = state.reshape(lay.size, n)
    q, f_now, qd_prev, q_prev, f_prev, z0, bias, _, _ = rows[:9]
    e0_last = qd_prev - q_prev
    # with a reference arriving part of the way into each period (mdl.split), the last
    # period held qd_prev, then the oldest queued reference from the switch on: a step
    held, ref_mean, target_then, step = held_references(law, rows)
    mean_c, end_c, solve = mdl.mean, mdl.end, mdl.solve
    extra: tuple[np.ndarray, ...] = ()
    if step is not None:
        assert mdl.split is not None and mdl.split_solve is not None
        mean_c, end_c, solve = mdl.split["mean"], mdl.split["end"], mdl.split_solve
        extra = (step,)
    # the last period's unknowns: the velocity at its start and the rest torque
    known = (e0_last, 0.0 * q, f_prev, z0, 0.0 * q, *extra)
    lhs_q = (q - q_prev) - e0_last + mdl.dot(end_c["e"], known)
    if extra:
        lhs_q = lhs_q - extra[0]
    lhs_f = f_now - mdl.dot(end_c["f"], known)
    s = solve
    v0 = s[0, 0] * lhs_q + s[0, 1] * lhs_f
    rest = s[1, 0] * lhs_q + s[1, 1] * lhs_f
    x = (e0_last, v0, f_prev, z0, rest, *extra)
    v_now = mdl.dot(end_c["v"], x)
    acc = (v_now - v0) / period
    half = 0.5 * period
    dq_mid = v_now + half * acc
    q_mid = q + half * v_now + (0.5 * half * half) * acc
    # the servo's mean torque over the last period: the mean error from the cubic through
    # the end states, the mean filtered velocity and integral state from the model
    h = law._hermite
    mean_e = ref_mean - (h[0] * q_prev + h[1] * v0 + h[2] * q + h[3] * v_now)
    mean_f = mdl.dot(mean_c["f"], x)
    mean_z = mdl.dot(mean_c["z"], x)
    mean = law._k * (servo.kp * mean_e - mean_f + mean_z)
    mean_dq = (q - q_prev) / period  # the joint's mean velocity, for friction
    bias_now = bias + law.bias_gain * missed_torque(law, mean, target_then, bias)
    e_v_mean = servo.kp * mean_e - mean_f
    z_now = z0 + law._dt_ti * law._steps * e_v_mean
    z_now, monitor_queue = reanchor(law, rows, (held, q, f_now, acc), z_now, e_v_mean, mean_z)
    r_ahead, kept = rest_ahead(law, rows, rest)
    q_ahead, v_ahead, f_ahead, z_ahead = _predict(law, rows, (q, v_now, f_now, z_now, r_ahead))
    tau_f_part = -mean if law.model_based else servo.ktau * acc - mean
    w = mdl.mean["tau"]
    e0_part = -(bias_now + w[1] * v_ahead + w[2] * f_ahead + w[3] * z_ahead + w[4] * rest) / w[0]
    mv = mdl.mean["v"]
    dq_mean_part = mv[1] * v_ahead + mv[2] * f_ahead + mv[3] * z_ahead + mv[4] * rest
    if lay.d:
        dq_mid = v_ahead + half * acc
        q_mid = q_ahead + half * v_ahead + (0.5 * half * half) * acc
    tail = ([q_ahead] if lay.d else []) + monitor_queue + kept
    return np.stack(
        (
            dq_mid,
            mean_dq,
            q_mid,
            bias_now,
            z_now,
            tau_f_part,
            e0_part,
            dq_mean_part,
            acc,
            0.5 * (q + q_prev),
            0.5 * (v_now + v0),
            rest,
            *tail,
        )
    )


def _predict(
    law: Any, rows: np.ndarray, now: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The state after the references already sent but not yet used."""
    q, v, f, z, rest = now
    lay, mdl = law._layout, law.filtered
    first = 0
    if mdl.split is not None:  # the oldest queued reference, from the switch on
        reference, head = rows[lay.references], mdl.split["head"]
        x = (reference - q, v, f, z, rest)
        q = reference - mdl.dot(head["e"], x)
        v, f, z = (mdl.dot(head[name], x) for name in ("v", "f", "z"))
        first = 1
    for i in range(first, lay.d):
        reference = rows[lay.references + i]
        x = (reference - q, v, f, z, rest)
        q = reference - mdl.dot(mdl.end["e"], x)
        v, f, z = (mdl.dot(mdl.end[name], x) for name in ("v", "f", "z"))
    return q, v, f, z
