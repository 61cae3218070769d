"""The servo's torque law fitted to a commissioning recording, under every hypothesis.

:func:`rank` fits, for each hypothesis of reference delay, monitor delay, sampling and mix,
the torque law tau_s = K (Kp e - dq + z), z' = (Kp e - dq) / Ti to the monitor by linear
least squares, and ranks the hypotheses; :func:`fit_hypothesis` refits the best one's gains by
Levenberg-Marquardt (docs/commissioning.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import product

import numpy as np
import scipy.optimize
import scipy.signal

from ffn.errors import ParameterError
from ffn.ident.motion import Recording
from ffn.ident.readings import ReadingScores, blended_inputs, window_weights
from ffn.ident.servo_samples import fit_velocity_filter, period_means
from ffn.models.servo import ServoGains
from ffn.timing import Timing

__all__ = [
    "LAST_SAMPLE_MARGIN",
    "MAX_REFERENCE_DELAY",
    "MONITOR_DELAYS",
    "MONITOR_LAGS_S",
    "PREFILTER_HZ",
    "Hypothesis",
    "ServoFit",
    "check_prefilter",
    "fit_hypothesis",
    "fit_servo",
    "fit_velocity_filter",
    "period_means",
    "rank",
]

#: Largest reference transport delay tried [controller periods]. Chosen: 3, one more than
#: the 0-2 cycles that external-control interfaces add (KUKA RSI, ABB EGM, Fanuc Stream
#: Motion buffer one or two cycles).
MAX_REFERENCE_DELAY = 3
#: Monitor delays tried [controller periods]: the reading of the period just ended, or of the
#: one before it.
MONITOR_DELAYS = (0, 1)
#: Current-loop time constants tried for a last-sample reading [s]. The monitor reports the
#: motor current, a first-order lag of the servo's torque command: a reading holds a blend
#: of the command's samples before the one it reports. Chosen: 0 to 0.35 ms in 25 us
#: steps, past the 0.05-0.3 ms of drives (issue 11), at a tenth of a 0.25 ms servo period.
MONITOR_LAGS_S = tuple(2.5e-5 * k for k in range(15))
#: Corner of the zero-phase low-pass through which the gains are fitted [Hz] (0: none).
#: The servo law holds at every frequency, but the servo's samples between two 1 ms
#: recordings are reconstructed (a cubic through the end states, a spline), which is exact
#: only for motion slow against the period. An elastic gear rings at tens to hundreds of Hz
#: after every reference step; there the reconstruction's error is correlated with the
#: regressors and biases the gains (measured on the ``typical`` UR5, the reading's lag
#: fitted: Kv +0.24 to +0.31 % on the three large joints, +0.00 to +0.20 % through the
#: filter; docs/commissioning.md). Fitting the band below the corner leaves that error out
#: and costs only data. Chosen: 50 Hz, a tenth of the 1 ms period's 500 Hz band; 20 and
#: 100 Hz gave the UR5's and KR 6's large-joint gains to within 0.06 % of 50 Hz's (measured
#: before the reading's lag was fitted).
PREFILTER_HZ = 50.0
#: A last-sample reading is preferred to a period mean only if it explains the monitor this
#: much better (residual ratio). Chosen: 0.8; the two differ by a fraction of the P part's
#: ripple, which a lag or a fractional delay mimics, and a wrong "last" costs far more than
#: a wrong "mean" (docs/robustness.md).
LAST_SAMPLE_MARGIN = 0.8


@dataclass(frozen=True)
class ServoFit:
    """The servo law of one joint fitted under one hypothesis.

    Attributes:
        gain: K = Ktau Kv [N·m·s/rad].
        kp: position gain Kp [1/s].
        ti: integral time Ti [s].
        std: standard errors of (gain, kp, ti), from the fit's Jacobian.
        residual_rms: RMS of monitor minus fit [N·m].
        torque_rms: RMS of the fitted torque's variation [N·m] (the scale of the residual).

    """

    gain: float
    kp: float
    ti: float
    std: tuple[float, float, float]
    residual_rms: float
    torque_rms: float


@dataclass(frozen=True)
class Hypothesis:
    """One way the arm could work: delays and what a reading holds, with its fit quality.

    Attributes:
        reference_delay: periods between writing a reference and the servo using it.
        monitor_delay: periods between a servo period and the reading that reports it.
        monitor_sampling: ``"mean"`` or ``"last"``.
        residual: the joints' residual RMS over their torque RMS, averaged over the joints.
        monitor_mix: the share of the period before in a reading (a lag of a fraction of
            a period: a current loop, a delay of a few servo periods).
        reference_delay_samples: servo samples of reference delay beyond the whole
            periods: each reference arrives that far into a period, the one before held
            until then.
        monitor_delay_samples: a last-sample reading's servo samples of delay beyond the
            whole periods: it holds the sample that many before the period's last.
        monitor_lag_s: the current loop's time constant a reading lags by [s] (it holds
            the motor current, not the command).

    """

    reference_delay: int
    monitor_delay: int
    monitor_sampling: str
    residual: float
    monitor_mix: float = 0.0
    reference_delay_samples: int = 0
    monitor_delay_samples: int = 0
    monitor_lag_s: float = 0.0


def fit_servo(
    inputs: tuple[np.ndarray, ...],
    torque: np.ndarray,
    period_s: float,
    start: tuple[float, float, float],
    *,
    mix: float = 0.0,
    prefilter_hz: float = PREFILTER_HZ,
) -> ServoFit:
    """Fit tau = K (Kp e - v + z), z' = (Kp e - v) / Ti, to one joint's period samples.

    ``inputs`` (:func:`reading_inputs`, one joint's columns) hold what the reading saw: the
    following error E and velocity V, and the integrals of both up to the samples read, SE
    and SV, so that z = z0 + (Kp SE - SV) / Ti, z0 an unknown constant; ``torque`` is the
    monitor in N·m. A reading that lags by ``mix`` of a period holds (1 - mix) of its
    period and ``mix`` of the one before.
    The residual is fitted through a zero-phase low-pass of corner ``prefilter_hz``
    (:data:`PREFILTER_HZ`; 0: unfiltered); ``residual_rms`` is the unfiltered residual's.

    Raises:
        ParameterError: ``prefilter_hz`` negative, not finite, or not below half the
            recording rate.

    """
    prefilter = _prefilter(prefilter_hz, period_s, torque.shape[0])
    e, v, se, sv = inputs
    tau_scale = float(np.std(torque)) or 1.0

    def model(p: np.ndarray) -> np.ndarray:
        gain, kp, inv_ti, z0 = p[0], p[1], p[2], p[3]
        z = z0 + inv_ti * (kp * se - sv)
        return _mixed(np.asarray(gain * (kp * e - v + z)), mix)

    g0, kp0, ti0 = start
    p0 = np.array([g0, kp0, 1.0 / ti0, float(np.mean(torque)) / g0])
    sol = scipy.optimize.least_squares(
        lambda p: prefilter(model(p) - torque) / tau_scale,
        p0,
        x_scale=np.abs(p0) + 1e-9,
        method="lm",
    )
    gain, kp, inv_ti = float(sol.x[0]), float(sol.x[1]), float(sol.x[2])
    resid = model(sol.x) - torque
    fitted_resid = prefilter(resid)  # the residual the fit minimised: its Jacobian's scale
    dof = max(1, resid.size - 4)
    sigma2 = float(fitted_resid @ fitted_resid) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * sigma2 / tau_scale**2
        std_g, std_kp, std_inv = (math.sqrt(max(cov[i, i], 0.0)) for i in range(3))
    except np.linalg.LinAlgError:
        std_g = std_kp = std_inv = math.inf
    ti = 1.0 / inv_ti if inv_ti > 0 else math.inf
    std_ti = std_inv / inv_ti**2 if inv_ti > 0 else math.inf
    fitted = model(sol.x)
    return ServoFit(
        gain=gain,
        kp=kp,
        ti=ti,
        std=(std_g, std_kp, std_ti),
        residual_rms=float(np.sqrt(np.mean(resid**2))),
        torque_rms=float(np.std(fitted)) or 1.0,
    )


def check_prefilter(corner_hz: float, period_s: float) -> None:
    """Refuse a prefilter corner that is negative, not finite or not below half the rate.

    Raises:
        ParameterError: naming the corner and the range allowed.

    """
    nyquist = 0.5 / period_s
    real = isinstance(corner_hz, (int, float)) and math.isfinite(corner_hz)
    if not (real and 0.0 <= corner_hz < nyquist):
        raise ParameterError(
            f"prefilter_hz must be finite, >= 0 and below half the recording rate "
            f"({nyquist:g} Hz), got {corner_hz!r}"
        )


def _prefilter(corner_hz: float, period_s: float, rows: int) -> Callable[[np.ndarray], np.ndarray]:
    """The low-pass of :func:`fit_servo`: second-order Butterworth, forward and back.

    The identity for a corner of 0.
    """
    check_prefilter(corner_hz, period_s)
    nyquist = 0.5 / period_s
    if corner_hz == 0.0:
        return lambda x: x
    b, a = scipy.signal.butter(2, corner_hz / nyquist)
    pad = min(3 * max(len(a), len(b)), rows - 1)
    return lambda x: np.asarray(scipy.signal.filtfilt(b, a, x, padlen=pad))


def reading_inputs(
    data: tuple[np.ndarray, ...], period_s: float, substeps: int, sample: int
) -> tuple[np.ndarray, ...]:
    """(E, V, SE, SV) of :func:`fit_servo` at one servo sample, all joints.

    From :func:`hypothesis_data`'s arrays for that ``sample``: within a period z grows by
    (Kp e - v) Ts / Ti per servo sample, so sample j sees j / N of the period's growth.
    """
    e, v, e_mean, v_mean = data[:4]
    w = (sample % substeps) / substeps * period_s
    zero = np.zeros((1, e.shape[1]))
    se = np.concatenate([zero, np.cumsum(e_mean, axis=0)[:-1]]) * period_s
    sv = np.concatenate([zero, np.cumsum(v_mean, axis=0)[:-1]]) * period_s
    return e, v, se + w * e_mean, sv + w * v_mean


def _mixed(x: np.ndarray, mix: float) -> np.ndarray:
    """(1 - mix) x_k + mix x_(k-1) along the first axis (the first row kept)."""
    if mix == 0.0:
        return x
    out = np.array(x, dtype=float)
    out[1:] = (1.0 - mix) * x[1:] + mix * x[:-1]
    return out


def hypothesis_data(
    rec: Recording,
    means: dict[str, np.ndarray],
    documented: ServoGains,
    timing: Timing,
    delays: tuple[int, int],
    samples: int = 0,
    sample: int = -1,
    velocity: str = "v",
) -> tuple[np.ndarray, ...]:
    """Per-joint arrays under one hypothesis: e, v at one servo sample, their means, torque.

    ``delays``: the reference's whole periods d and the monitor's m. ``samples``: servo
    samples of reference delay beyond the d; the period's mean reference is then that share
    of the reference before and the rest of its own, and a sample sees its own from sample
    ``samples`` on. ``sample``: which of the period's samples (-1: its last). ``velocity``:
    the servo's velocity at its samples, ``means[velocity]``. The torque is the monitor's,
    in N·m.
    """
    d, m = delays
    sample %= timing.substeps
    q_seen, v_seen = means["q"][sample], means[velocity][sample]
    q_mean, v_mean = means["mean_q"], means[velocity].mean(axis=0)  # what z integrates
    # period k (rows of `means`) runs from sample k to k+1 under the reference written at
    # sample k+1-d; its reading arrives at sample k+1+m
    shift = MAX_REFERENCE_DELAY + 1
    rows = slice(shift, q_seen.shape[0] - 1)
    qd = rec.qd[1 - d + shift : rec.qd.shape[0] - d - 1]
    mon = rec.monitor[1 + m + shift : rec.monitor.shape[0] - 1 + m]
    k_rows = min(qd.shape[0], mon.shape[0], q_seen[rows].shape[0])
    torque = mon[:k_rows] * documented.monitor_scale
    qd_mean = qd_seen = qd[:k_rows]
    if samples:
        phi = samples / timing.substeps
        before = rec.qd[shift - d : shift - d + k_rows]
        qd_mean = phi * before + (1.0 - phi) * qd_mean
        if sample < samples:  # the sample is before the reference's switch
            qd_seen = before
    e = qd_seen - q_seen[rows][:k_rows]
    v = v_seen[rows][:k_rows]
    e_mean = qd_mean - q_mean[rows][:k_rows]
    return e, v, e_mean, v_mean[rows][:k_rows], torque


def fit_hypothesis(
    data: tuple[np.ndarray, ...],
    documented: ServoGains,
    timing: Timing,
    mix: float = 0.0,
    prefilter_hz: float = PREFILTER_HZ,
) -> list[ServoFit]:
    """The nonlinear fit of every joint under one hypothesis (through the prefilter).

    ``data``: the hypothesis's (E, V, SE, SV, torque) from :func:`rank`, its reading's
    window, delay and lag already in them (``mix`` 0 then).
    """
    *inputs, torque = data
    return [
        fit_servo(
            tuple(x[:, j] for x in inputs),
            torque[:, j],
            timing.controller_period_s,
            (
                float(documented.ktau[j] * documented.kv[j]),
                float(documented.kp[j]),
                float(documented.ti[j]),
            ),
            mix=mix,
            prefilter_hz=prefilter_hz,
        )
        for j in range(documented.n)
    ]


def rank(
    rec: Recording,
    means: dict[str, np.ndarray],
    documented: ServoGains,
    timing: Timing,
    reference: tuple[int, int] | None = None,
) -> tuple[list[tuple[float, Hypothesis]], tuple[np.ndarray, ...]]:
    """Every hypothesis with its joints' mean linear-fit residual, best first, and the best's data.

    ``reference``: the reference delay (whole periods, servo samples beyond them) when it
    is known (ffn.ident.delay_fit); None: every whole delay up to
    :data:`MAX_REFERENCE_DELAY` is tried. A reading, a period mean or a last sample, is
    tried at each of the period's servo samples of delay beyond the monitor's whole periods
    and with each current-loop lag of :data:`MONITOR_LAGS_S` (:func:`window_weights`). A
    last-sample hypothesis must beat the best period-mean one by :data:`LAST_SAMPLE_MARGIN`
    to rank first. The data, (E, V, SE, SV, torque) for :func:`fit_hypothesis`, are kept for
    the first only (each hypothesis's would be a copy of the recording).
    """
    scored: list[tuple[float, Hypothesis, tuple[int, int, int, str, int, np.ndarray]]] = []
    delays = [(d, 0) for d in range(MAX_REFERENCE_DELAY + 1)] if reference is None else [reference]
    n_sub = timing.substeps
    # a mean over the backward differences or over the velocities at the samples (a servo
    # that reads the joint's velocity), one sample at its own velocity; a filtered velocity
    # is the same at the samples either way (ffn.ident.servo_samples.filtered_means)
    samplings = {"v": ("mean",), "v_one": ("mean", "last")}
    if means["v_one"] is means["v"]:
        samplings = {"v": ("mean", "last")}
    weights = {
        (sampling, lag): window_weights(sampling, lag, timing)
        for sampling in ("mean", "last")
        for lag in MONITOR_LAGS_S
    }
    reach = n_sub - 1 + max(len(w) for w in weights.values())
    for (d, j), m, (velocity, readings) in product(delays, MONITOR_DELAYS, samplings.items()):
        by_sample, torque = _by_sample(rec, means, documented, timing, (d, j, m), velocity)
        scores = ReadingScores(by_sample, torque, reach)
        for sampling, lag, back in product(readings, MONITOR_LAGS_S, range(n_sub)):
            blend = weights[sampling, lag]
            score = scores.score(back, blend)
            h = _hypothesis((d, j), (m, back), sampling, lag, score, n_sub)
            scored.append((score, h, (d, j, m, velocity, back, blend)))
    scored.sort(key=lambda r: r[0])
    best_mean = next(r for r in scored if r[1].monitor_sampling == "mean")
    if scored[0][1].monitor_sampling == "last" and scored[0][0] > LAST_SAMPLE_MARGIN * best_mean[0]:
        scored.remove(best_mean)
        scored.insert(0, best_mean)
    d, j, m, velocity, back, blend = scored[0][2]
    by_sample, torque = _by_sample(rec, means, documented, timing, (d, j, m), velocity)
    best = (*blended_inputs(by_sample, back, blend), torque)
    return [(score, h) for score, h, _ in scored], best


def _by_sample(
    rec: Recording,
    means: dict[str, np.ndarray],
    documented: ServoGains,
    timing: Timing,
    delays: tuple[int, int, int],
    velocity: str,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`reading_inputs` at a period's samples under delays (d, j, m); the torque.

    The inputs stacked, (N, 4, rows, n), for :class:`~ffn.ident.readings.ReadingScores`.
    """
    d, j, m = delays
    out = []
    for sample in range(timing.substeps):
        data = hypothesis_data(rec, means, documented, timing, (d, m), j, sample, velocity)
        out.append(reading_inputs(data, timing.controller_period_s, timing.substeps, sample))
    return np.array(out), data[4]


def _hypothesis(
    reference: tuple[int, int],
    monitor: tuple[int, int],
    sampling: str,
    lag_s: float,
    score: float,
    substeps: int,
) -> Hypothesis:
    """A reading's hypothesis as the law takes it.

    A period mean's samples of delay become its mix (the share of the period before in
    it), a last sample's its samples of delay.
    """
    (d, j), (m, back) = reference, monitor
    if sampling == "mean":
        return Hypothesis(d, m, sampling, score, back / substeps, j, 0, lag_s)
    return Hypothesis(d, m, sampling, score, 0.0, j, back, lag_s)
