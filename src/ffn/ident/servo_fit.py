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

import numpy as np
import scipy.optimize
import scipy.signal

from ffn.errors import ParameterError
from ffn.ident.motion import Recording
from ffn.ident.servo_samples import fit_velocity_filter, period_means
from ffn.models.servo import ServoGains
from ffn.timing import MONITOR_SAMPLINGS, Timing

__all__ = [
    "LAST_SAMPLE_MARGIN",
    "MAX_REFERENCE_DELAY",
    "MONITOR_DELAYS",
    "MONITOR_MIXES",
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
#: Shares of the period before in a period-mean reading tried. Chosen: steps of 0.05 from 0
#: to 0.9: a current loop of 0.05-0.3 ms lags a 1 ms period's mean by 5-30 % of a period,
#: and a delay of one to three 0.25 ms servo periods by 25-75 %.
MONITOR_MIXES = tuple(0.05 * k for k in range(19))
#: Corner of the zero-phase low-pass through which the gains are fitted [Hz] (0: none).
#: The servo law holds at every frequency, but the servo's samples between two 1 ms
#: recordings are reconstructed (a cubic through the end states, a spline), which is exact
#: only for motion slow against the period. An elastic gear rings at tens to hundreds of Hz
#: after every reference step; there the reconstruction's error is correlated with the
#: regressors and biases the gains (measured on the ``typical`` UR5: Kp -0.2 to -0.5 %, K
#: +0.5 to +1.6 % on the three large joints, against -0.04 to +0.01 % and +0.0 to +0.2 %
#: with rigid gears). Fitting the band below the corner leaves that error out and costs only
#: data. Chosen: 50 Hz, a tenth of the 1 ms period's 500 Hz band; 20 and 100 Hz gave the
#: UR5's and KR 6's large-joint gains to within 0.06 % of 50 Hz's (docs/commissioning.md).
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

    """

    reference_delay: int
    monitor_delay: int
    monitor_sampling: str
    residual: float
    monitor_mix: float = 0.0
    reference_delay_samples: int = 0
    monitor_delay_samples: int = 0


def fit_servo(
    seen: tuple[np.ndarray, np.ndarray],
    mean: tuple[np.ndarray, np.ndarray],
    torque: np.ndarray,
    period_s: float,
    substeps: int,
    start: tuple[float, float, float],
    *,
    last: bool = False,
    mix: float = 0.0,
    prefilter_hz: float = PREFILTER_HZ,
    back: int = 0,
) -> ServoFit:
    """Fit tau = K (Kp e - v + z), z' = (Kp e - v) / Ti, to one joint's period samples.

    ``seen`` holds the following error e and velocity v the reading's servo samples saw
    (their mean, or one sample's, ``back`` before the last, when ``last``), ``mean`` the
    period means of both (the integrator sums those), ``torque`` the monitor in N·m; z
    starts at an unknown constant. Within a period z grows by (Kp e - v) Ts / Ti per servo
    sample, so the period mean sees (N - 1) / (2 N) of the period's growth and the sample
    ``back`` before the last (N - 1 - back) / N. A reading that
    lags by ``mix`` of a period holds (1 - mix) of its period and ``mix`` of the one before.
    The residual is fitted through a zero-phase low-pass of corner ``prefilter_hz``
    (:data:`PREFILTER_HZ`; 0: unfiltered); ``residual_rms`` is the unfiltered residual's.

    Raises:
        ParameterError: ``prefilter_hz`` negative, not finite, or not below half the
            recording rate.

    """
    prefilter = _prefilter(prefilter_hz, period_s, torque.shape[0])
    e, v = seen
    within = _within(substeps, last, back)
    se = np.concatenate([[0.0], np.cumsum(mean[0])[:-1]]) * period_s
    sv = np.concatenate([[0.0], np.cumsum(mean[1])[:-1]]) * period_s
    tau_scale = float(np.std(torque)) or 1.0

    def model(p: np.ndarray) -> np.ndarray:
        gain, kp, inv_ti, z0 = p[0], p[1], p[2], p[3]
        e_v_mean = kp * mean[0] - mean[1]
        z = z0 + inv_ti * (kp * se - sv) + inv_ti * within * period_s * e_v_mean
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


def _regressors(
    seen: tuple[np.ndarray, np.ndarray],
    mean: tuple[np.ndarray, np.ndarray],
    period_s: float,
    substeps: int,
    last: bool,
    back: int = 0,
) -> np.ndarray:
    """The servo law as a linear regression, (rows, 5): K Kp, -K, K Kp / Ti, -K / Ti, K z0.

    The same model as :func:`fit_servo` with its five products of parameters free: a
    linear least-squares fit that ranks the hypotheses quickly.
    """
    within = _within(substeps, last, back)
    se = np.concatenate([[0.0], np.cumsum(mean[0])[:-1]]) * period_s
    sv = np.concatenate([[0.0], np.cumsum(mean[1])[:-1]]) * period_s
    w = within * period_s
    return np.column_stack(
        [seen[0], seen[1], se + w * mean[0], sv + w * mean[1], np.ones_like(seen[0])]
    )


def _within(substeps: int, last: bool, back: int) -> float:
    """The share of a period's integral growth a reading sees (mean, or one sample)."""
    if last:
        return (substeps - 1.0 - back) / substeps
    return (substeps - 1.0) / (2.0 * substeps)


def _mixed(x: np.ndarray, mix: float) -> np.ndarray:
    """(1 - mix) x_k + mix x_(k-1) along the first axis (the first row kept)."""
    if mix == 0.0:
        return x
    out = np.array(x, dtype=float)
    out[1:] = (1.0 - mix) * x[1:] + mix * x[:-1]
    return out


def _linear_residual(a: np.ndarray, torque: np.ndarray) -> float:
    """Residual RMS of the linear fit over the torque's RMS variation."""
    coef = np.linalg.lstsq(a, torque, rcond=None)[0]
    fitted = a @ coef
    scale = float(np.std(fitted)) or 1.0
    return float(np.sqrt(np.mean((fitted - torque) ** 2))) / scale


def hypothesis_data(
    rec: Recording,
    means: dict[str, np.ndarray],
    documented: ServoGains,
    timing: Timing,
    delays: tuple[int, int, str],
    samples: int = 0,
    back: int = 0,
) -> tuple[np.ndarray, ...]:
    """Per-joint arrays under one hypothesis: e and v seen, their means, torque [N·m].

    ``samples``: servo samples of reference delay beyond the ``d`` whole periods; the
    period's mean reference is then that share of the reference before and the rest of
    its own, and a sample sees its own from sample ``samples`` on. ``back``: a last-sample
    reading holds the sample that many before the period's last.
    """
    d, m, sampling = delays
    last = sampling == "last"
    tag = f"_{back}" if back else ""
    q_seen = means["last_q" + tag] if last else means["mean_q"]
    v_seen = means["last_v" + tag] if last else means["mean_v"]
    q_mean, v_mean = means["mean_q"], means["mean_v"]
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
        if timing.substeps - 1 - back < samples:  # the sample read is before the switch
            qd_seen = before
    e = (qd_seen if last else qd_mean) - q_seen[rows][:k_rows]
    v = v_seen[rows][:k_rows]
    e_mean = qd_mean - q_mean[rows][:k_rows]
    return e, v, e_mean, v_mean[rows][:k_rows], torque


def fit_hypothesis(
    data: tuple[np.ndarray, ...],
    documented: ServoGains,
    timing: Timing,
    last: bool,
    mix: float = 0.0,
    prefilter_hz: float = PREFILTER_HZ,
    back: int = 0,
) -> list[ServoFit]:
    """The nonlinear fit of every joint under one hypothesis (through the prefilter)."""
    e, v, e_mean, v_mean, torque = data
    return [
        fit_servo(
            (e[:, j], v[:, j]),
            (e_mean[:, j], v_mean[:, j]),
            torque[:, j],
            timing.controller_period_s,
            timing.substeps,
            (
                float(documented.ktau[j] * documented.kv[j]),
                float(documented.kp[j]),
                float(documented.ti[j]),
            ),
            last=last,
            mix=mix,
            prefilter_hz=prefilter_hz,
            back=back,
        )
        for j in range(documented.n)
    ]


def rank(
    rec: Recording,
    means: dict[str, np.ndarray],
    documented: ServoGains,
    timing: Timing,
    reference: tuple[int, int] | None = None,
) -> list[tuple[float, Hypothesis, tuple[np.ndarray, ...]]]:
    """Every hypothesis with its joints' mean linear-fit residual, best first.

    ``reference``: the reference delay (whole periods, servo samples beyond them) when it
    is known (ffn.ident.delay_fit); None: every whole delay up to
    :data:`MAX_REFERENCE_DELAY` is tried. A last-sample hypothesis must beat the best
    period-mean one by :data:`LAST_SAMPLE_MARGIN` to rank first.
    """
    ranked = []
    delays = [(d, 0) for d in range(MAX_REFERENCE_DELAY + 1)] if reference is None else [reference]
    for d, j in delays:
        for m in MONITOR_DELAYS:
            for sampling, back in _readings(timing.substeps):
                hyp = (d, m, sampling)
                data = hypothesis_data(rec, means, documented, timing, hyp, j, back)
                last = sampling == "last"
                cols = [
                    _regressors(
                        (data[0][:, i], data[1][:, i]),
                        (data[2][:, i], data[3][:, i]),
                        timing.controller_period_s,
                        timing.substeps,
                        last,
                        back,
                    )
                    for i in range(documented.n)
                ]
                for mix in (0.0,) if last else MONITOR_MIXES:
                    score = float(
                        np.mean(
                            [
                                _linear_residual(_mixed(a, mix), data[4][:, i])
                                for i, a in enumerate(cols)
                            ]
                        )
                    )
                    h = Hypothesis(d, m, sampling, score, mix, j, back)
                    ranked.append((score, h, data))
    ranked.sort(key=lambda r: r[0])
    best_mean = next(r for r in ranked if r[1].monitor_sampling == "mean")
    if ranked[0][1].monitor_sampling == "last" and ranked[0][0] > LAST_SAMPLE_MARGIN * best_mean[0]:
        ranked.remove(best_mean)
        ranked.insert(0, best_mean)
    return ranked


def _readings(substeps: int) -> list[tuple[str, int]]:
    """What a reading may hold: the period mean, or one of its samples.

    A sample ``back`` of them before the period's last (a whole period more is a monitor
    delay of one).
    """
    return [
        (sampling, back)
        for sampling in MONITOR_SAMPLINGS
        for back in (range(substeps) if sampling == "last" else (0,))
    ]
