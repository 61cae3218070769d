"""What the servo's samples saw, reconstructed from a recording at the controller period.

The servo samples its encoder N times a period; a recording holds q and dq once a period.
:func:`period_means` gives, per period, the mean position and velocity over its servo
samples and both at each sample; :func:`filtered_means` the same for a drive whose velocity
loop reads a first-order filtered velocity, whose time constant :func:`fit_velocity_filter`
finds from the dq the arm reports. ffn.ident.servo_fit fits the servo's torque law to these.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.interpolate
import scipy.signal

from ffn.ident.motion import Recording
from ffn.timing import Timing

__all__ = [
    "FILTER_GRID_S",
    "FILTER_MARGIN",
    "filtered_means",
    "fit_velocity_filter",
    "period_means",
]

#: Velocity filter time constants tried [s]. Chosen: 0 to 1.5 ms in 25 us steps, past the
#: 0-1 ms of drives (issue 11), at a tenth of a 0.25 ms servo period.
FILTER_GRID_S = tuple(2.5e-5 * k for k in range(61))
#: A filter is reported only if it explains the reported velocity this much better than
#: none (ratio of mean-square errors). Chosen: 0.5: the spline between 1 ms samples leaves
#: an error floor that a short filter would otherwise fit.
FILTER_MARGIN = 0.5


def period_means(rec: Recording, period_s: float, substeps: int) -> dict[str, np.ndarray]:
    """What the servo's samples saw over each recorded period (rows 1..N-1), per joint.

    The period from sample k-1 to sample k: the mean position over its servo samples from
    the cubic through the end states, and the mean backward-difference velocity (the
    position change over the period, corrected for the samples' offset); and at each of the
    period's servo samples j = 0..N-1, at its place j / N in the period (``q``,
    ``v``: shape (N, rows, n), each period's mean exact); ``v_one`` the velocity interpolated
    linearly between the end states, for one sample read alone (the law's model of it).
    """
    q0, v0, q1, v1 = rec.q[:-1], rec.dq[:-1], rec.q[1:], rec.dq[1:]
    s = np.arange(substeps) / substeps
    h = (
        np.mean(2 * s**3 - 3 * s**2 + 1),
        np.mean(s**3 - 2 * s**2 + s) * period_s,
        np.mean(-2 * s**3 + 3 * s**2),
        np.mean(s**3 - s**2) * period_s,
    )
    mean_q = h[0] * q0 + h[1] * v0 + h[2] * q1 + h[3] * v1
    mean_v = (q1 - q0) / period_s + (v0 - v1) / substeps
    p = s[:, None, None]  # each sample's place in the period
    q = (
        (2 * p**3 - 3 * p**2 + 1) * q0
        + (p**3 - 2 * p**2 + p) * period_s * v0
        + (-2 * p**3 + 3 * p**2) * q1
        + (p**3 - p**2) * period_s * v1
    )
    # each sample's velocity, linear between the end states (``v_one``, what a one-sample
    # reading and the law's model of it use), and the same shifted so that the period's
    # mean is its exact backward-difference mean (``v``, for a reading over samples)
    one = v0 + p * (v1 - v0)
    v = one + (mean_v - one.mean(axis=0))
    return {"mean_q": mean_q, "mean_v": mean_v, "q": q, "v": v, "v_one": one}


def _servo_rate(rec: Recording, timing: Timing) -> tuple[np.ndarray, np.ndarray]:
    """Positions at every servo sample of periods 1..N-1, and backward differences there.

    The positions from a cubic spline through the recorded ones; (K N, n) each.
    """
    period, n_sub, ts = timing.controller_period_s, timing.substeps, timing.servo_period_s
    k = rec.t.shape[0]
    fine = period * np.arange(k - 1)[:, None] + ts * np.arange(n_sub)[None, :]
    fine = np.append((fine + rec.t[0]).ravel(), rec.t[-1])
    q = scipy.interpolate.CubicSpline(rec.t, rec.q, axis=0)(fine)
    return q[:-1], np.diff(q, axis=0) / ts


def _low_pass(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """y_j = y_(j-1) + a (x_j - y_(j-1)), a = 1 - exp(-dt / tau), started at x_0."""
    if tau == 0.0:
        return x
    a = 1.0 - math.exp(-dt / tau)
    y, _ = scipy.signal.lfilter([a], [1.0, a - 1.0], x, axis=0, zi=(1.0 - a) * x[:1])
    return np.asarray(y)


def fit_velocity_filter(rec: Recording, timing: Timing) -> float:
    """The drive's velocity filter [s], from the dq the arm reported.

    The first-order filter of the positions' backward differences at the servo period that
    reproduces the reported dq best; 0 unless it does so :data:`FILTER_MARGIN` better than
    no filter.
    """
    _, raw = _servo_rate(rec, timing)
    n_sub, ts = timing.substeps, timing.servo_period_s
    measured = rec.dq[1 : 1 + raw.shape[0] // n_sub]
    skip = 50  # chosen: 50 periods for the filter's start to be forgotten
    errors = []
    for tau in FILTER_GRID_S:
        reported = _low_pass(raw, ts, tau)[n_sub - 1 :: n_sub]
        k = min(reported.shape[0], measured.shape[0])
        errors.append(float(np.mean((reported[skip:k] - measured[skip:k]) ** 2)))
    best = int(np.argmin(errors))
    return FILTER_GRID_S[best] if errors[best] < FILTER_MARGIN * errors[0] else 0.0


def filtered_means(rec: Recording, timing: Timing, tau: float) -> dict[str, np.ndarray]:
    """:func:`period_means` for a drive whose servo reads the filtered velocity.

    From the servo-rate reconstruction: the mean position and filtered velocity over each
    period's servo samples, and both at each sample (rows as :func:`period_means`).
    """
    q, raw = _servo_rate(rec, timing)
    n_sub = timing.substeps
    f = _low_pass(raw, timing.servo_period_s, tau)
    # the servo's samples of period k use f after the previous sample's difference
    f_used = np.vstack([rec.dq[:1], f[:-1]])
    periods = q.shape[0] // n_sub
    shape = (periods, n_sub, q.shape[1])
    qs, fs = q[: periods * n_sub].reshape(shape), f_used[: periods * n_sub].reshape(shape)
    v = fs.transpose(1, 0, 2)  # the filtered velocity: one reading over samples or alone
    return {
        "mean_q": qs.mean(axis=1),
        "mean_v": fs.mean(axis=1),
        "q": qs.transpose(1, 0, 2),
        "v": v,
        "v_one": v,
    }
