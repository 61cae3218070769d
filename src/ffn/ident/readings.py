"""What a monitor reading holds, as weights of the servo's samples, and its linear fit's score.

A reading is the servo's torque commands at its samples, weighed by its window (the last
sample, or the period's N), shifted by its delay in samples and smoothed by the current
loop's lag (:func:`window_weights`). Its inputs to the servo law are the same blend of the
inputs at each sample (:func:`blended_inputs`). :class:`ReadingScores` scores every blend of
one recording's inputs by the residual of the linear servo law fitted to the torque, from
one Gram matrix of all the samples' inputs, instead of a least-squares fit per blend
(docs/commissioning.md, step 3).
"""

from __future__ import annotations

import math

import numpy as np

from ffn.timing import Timing

__all__ = [
    "LAG_WEIGHT_FLOOR",
    "ReadingScores",
    "blended_inputs",
    "lag_weights",
    "shifted_samples",
    "window_weights",
]

#: The lag's blend is cut where its weights fall below this (chosen: 1e-4 of the reading).
LAG_WEIGHT_FLOOR = 1e-4
#: Inputs (E, V, SE, SV) of the servo law at each sample.
_INPUTS = 4


def lag_weights(lag_s: float, servo_period_s: float) -> np.ndarray:
    """Weights of the command's samples (the one read first) in a lagging current's sample.

    A first-order current loop under a command c held over each servo sample: the current
    i_(j+1) = c_j + (i_j - c_j) e^-x, x = Ts / lag, and the sample's mean current
    (1 - mu) c_j + mu i_j, mu = (1 - e^-x) / x. The weights sum to 1; [1] without a lag.
    """
    if lag_s == 0.0:
        return np.ones(1)
    x = servo_period_s / lag_s
    decay = math.exp(-x)
    mu = -math.expm1(-x) / x
    count = 1 + max(1, math.ceil(math.log(LAG_WEIGHT_FLOOR) / -x))
    tail = mu * (1.0 - decay) * decay ** np.arange(count - 1)
    return np.concatenate([[1.0 - mu], tail / tail.sum() * mu])


def window_weights(sampling: str, lag_s: float, timing: Timing) -> np.ndarray:
    """Weights of the servo's torque commands in one reading, the latest first.

    The reading's window (one sample, or the period's N samples, ``sampling``) smoothed by
    the current loop's lag (:func:`lag_weights`); they sum to 1.
    """
    n_sub = timing.substeps
    window = np.ones(1) if sampling == "last" else np.full(n_sub, 1.0 / n_sub)
    return np.convolve(window, lag_weights(lag_s, timing.servo_period_s))


def shifted_samples(by_sample: np.ndarray, count: int) -> np.ndarray:
    """The inputs at the ``count`` samples before a period's last, the latest first.

    ``by_sample[j]``: the inputs at a period's sample j, (N, 4, rows, n). Sample k before
    the last, for k >= N, lies in an earlier period: its rows that many periods earlier, the
    first row standing in before the recording. Returns (count, 4, rows, n).
    """
    n_sub, rows = by_sample.shape[0], by_sample.shape[2]
    out = np.empty((count, *by_sample.shape[1:]))
    for k in range(count):
        periods, within = divmod(k, n_sub)
        x = by_sample[n_sub - 1 - within]
        periods = min(periods, rows)
        out[k, :, periods:] = x[:, : rows - periods]
        out[k, :, :periods] = x[:, :1]
    return out


def blended_inputs(by_sample: np.ndarray, back: int, weights: np.ndarray) -> np.ndarray:
    """The inputs of a reading that weighs the samples from ``back`` before the last on.

    ``by_sample`` as for :func:`shifted_samples`; ``weights[k]`` is the weight of the sample
    ``back`` + k before the last. Returns (E, V, SE, SV) stacked, (4, rows, n).
    """
    samples = shifted_samples(by_sample, back + len(weights))[back:]
    return np.tensordot(weights, samples, axes=1)


class ReadingScores:
    """The linear servo law's residual for every blend of one recording's sample inputs.

    For joint i the regressors of a blend w from ``back`` on are A = sum_k w_k X_(back+k)
    with a constant column, X_k the inputs at the k-th sample before a period's last
    (:func:`shifted_samples`). Their least-squares residual against the torque t needs only
    A^T A, A^T t and t^T t, each a weighted sum over the Gram matrix of [X_0 .. X_K, 1, t],
    computed once. The score is the joints' mean residual RMS over the fitted torque's
    standard deviation, as a least-squares fit per blend gives it (the two agree to about
    1e-10 on the commissioning recordings; ``tests/test_commission.py``).
    """

    def __init__(self, by_sample: np.ndarray, torque: np.ndarray, count: int) -> None:
        """Gram matrices of the inputs at ``count`` samples before the last, per joint.

        ``by_sample``: (N, 4, rows, n); ``torque``: (rows, n) [N·m]; ``count``: the longest
        reach, back + len(weights), that :meth:`score` will be asked for.
        """
        x = shifted_samples(by_sample, count)  # (count, 4, rows, n)
        rows, n = torque.shape
        cols = x.transpose(3, 2, 0, 1).reshape(n, rows, count * _INPUTS)
        full = np.concatenate([cols, np.ones((n, rows, 1)), torque.T[:, :, None]], axis=2)
        self._gram = full.transpose(0, 2, 1) @ full  # (n, 4 count + 2, 4 count + 2)
        self._rows, self._count = rows, count

    def score(self, back: int, weights: np.ndarray) -> float:
        """The joints' mean residual RMS over the fitted torque's RMS variation."""
        if back + len(weights) > self._count:
            raise ValueError(f"a reach of {back + len(weights)} beyond the {self._count} held")
        g, rows, k4 = self._gram, self._rows, self._count * _INPUTS
        lo, hi = _INPUTS * back, _INPUTS * (back + len(weights))
        # the blend as a map of the held columns to the regressors, then the constant, t
        w = np.zeros((hi - lo + 2, _INPUTS + 2))
        w[: hi - lo, :_INPUTS] = np.kron(weights[:, None], np.eye(_INPUTS))
        w[-2, _INPUTS], w[-1, _INPUTS + 1] = 1.0, 1.0
        cols = np.r_[lo:hi, k4, k4 + 1]
        h = w.T @ g[:, cols[:, None], cols[None, :]] @ w  # (n, 6, 6): [A, t]^T [A, t]
        aa, at, tt = h[:, :-1, :-1], h[:, :-1, -1], h[:, -1, -1]
        # the minimum-norm least-squares coefficients, through the columns scaled to unit
        # norm (a pseudo-inverse: a joint whose regressors are dependent is fitted as lstsq)
        scale = 1.0 / np.sqrt(np.maximum(np.diagonal(aa, axis1=1, axis2=2), 1e-300))
        scaled = aa * scale[:, :, None] * scale[:, None, :]
        lam, vec = np.linalg.eigh(scaled)
        keep = lam > 1e-13 * lam[:, -1:]
        inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
        coef = scale * np.einsum("nij,nj,nkj,nk->ni", vec, inv, vec, scale * at)
        fitted_sq = np.einsum("ni,nij,nj->n", coef, aa, coef)
        residual_sq = np.maximum(tt - 2.0 * np.einsum("ni,ni->n", coef, at) + fitted_sq, 0.0)
        mean_t = h[:, -2, -1] / rows
        variance = fitted_sq / rows - mean_t**2
        spread = np.where(variance > 0.0, np.sqrt(np.maximum(variance, 0.0)), 1.0)
        return float(np.mean(np.sqrt(residual_sq / rows) / spread))
