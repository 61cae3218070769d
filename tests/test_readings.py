"""A reading's blend of the servo's samples, and its score from one Gram matrix.

Checked against independent computations: the blend as an explicit sum over the samples,
sample by sample and period by period; the score as a least-squares fit per blend
(numpy.linalg.lstsq) of the servo law's five regressors.
"""

from __future__ import annotations

import numpy as np
import pytest

from ffn.ident.readings import ReadingScores, blended_inputs, lag_weights, window_weights
from ffn.timing import Timing


def _sample_inputs(rng: np.random.Generator, n_sub: int, rows: int, n: int) -> np.ndarray:
    """Inputs (E, V, SE, SV) at each of a period's samples: smooth, of different scales."""
    t = np.arange(rows)[:, None] * 1e-3
    base = np.sin(2 * np.pi * (0.7 + rng.random((1, n))) * t)
    out = np.empty((n_sub, 4, rows, n))
    for j in range(n_sub):
        for c, size in enumerate((1e-3, 1e-1, 1e-5, 1e-4)):
            out[j, c] = size * (base * (1 + 0.1 * c) + 0.3 * rng.standard_normal((rows, n)))
    return out


def _naive_blend(by_sample: np.ndarray, back: int, weights: np.ndarray) -> np.ndarray:
    """The blend sample by sample: sample back + k before the last, periods earlier as rows."""
    n_sub, rows = by_sample.shape[0], by_sample.shape[2]
    out = np.zeros(by_sample.shape[1:])
    for k, weight in enumerate(weights):
        periods, within = divmod(back + k, n_sub)
        x = by_sample[n_sub - 1 - within]
        for r in range(rows):
            out[:, r] += weight * x[:, max(r - periods, 0)]
    return out


def _lstsq_score(inputs: np.ndarray, torque: np.ndarray) -> float:
    """The joints' mean residual RMS over the fitted torque's std, one lstsq per joint."""
    residuals = []
    for i in range(torque.shape[1]):
        a = np.column_stack([*(x[:, i] for x in inputs), np.ones(torque.shape[0])])
        fitted = a @ np.linalg.lstsq(a, torque[:, i], rcond=None)[0]
        scale = float(np.std(fitted)) or 1.0
        residuals.append(float(np.sqrt(np.mean((fitted - torque[:, i]) ** 2))) / scale)
    return float(np.mean(residuals))


def test_blend_is_the_sum_over_the_samples() -> None:
    rng = np.random.default_rng(1)
    by_sample = _sample_inputs(rng, 4, 60, 2)
    weights = window_weights("mean", 2e-4, Timing(1e-3, 2.5e-4))
    for back in range(4):
        got = blended_inputs(by_sample, back, weights)
        np.testing.assert_allclose(got, _naive_blend(by_sample, back, weights), atol=1e-15)


def test_lag_weights_are_the_first_order_loop() -> None:
    """The weights of a first-order current loop sum to 1 and decay by e^-(Ts/lag)."""
    w = lag_weights(1e-4, 2.5e-4)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(w[2:] / w[1:-1], np.exp(-2.5), rtol=1e-12)
    assert lag_weights(0.0, 2.5e-4).tolist() == [1.0]


@pytest.mark.parametrize("sampling", ["mean", "last"])
def test_gram_score_is_the_least_squares_fit(sampling: str) -> None:
    rng = np.random.default_rng(2)
    n_sub, rows, n = 4, 400, 3
    by_sample = _sample_inputs(rng, n_sub, rows, n)
    timing = Timing(1e-3, 2.5e-4)
    weights = {lag: window_weights(sampling, lag, timing) for lag in (0.0, 1e-4, 3e-4)}
    reach = n_sub - 1 + max(len(w) for w in weights.values())
    truth = blended_inputs(by_sample, 1, weights[1e-4])
    coef = np.array([2.0, -3.0, 40.0, -50.0])
    torque = np.einsum("c,crn->rn", coef, truth) * 1e3 + 0.05 * rng.standard_normal((rows, n))
    scores = ReadingScores(by_sample, torque, reach)
    for lag, w in weights.items():
        for back in range(n_sub):
            expected = _lstsq_score(blended_inputs(by_sample, back, w), torque)
            assert scores.score(back, w) == pytest.approx(expected, rel=1e-9), (lag, back)
    # the blend the torque was made from fits best
    best = min((scores.score(b, w), b, lag) for lag, w in weights.items() for b in range(n_sub))
    assert best[1:] == (1, 1e-4)


def test_gram_score_of_dependent_regressors_is_lstsq() -> None:
    """A joint whose regressors are dependent (one input all zero) is scored as lstsq does."""
    rng = np.random.default_rng(3)
    by_sample = _sample_inputs(rng, 2, 200, 2)
    by_sample[:, 1, :, 0] = 0.0  # joint 1 reads no velocity
    torque = rng.standard_normal((200, 2)) + 1e3 * by_sample[1, 0]
    w = window_weights("last", 0.0, Timing(1e-3, 5e-4))
    scores = ReadingScores(by_sample, torque, 2)
    expected = _lstsq_score(blended_inputs(by_sample, 0, w), torque)
    assert scores.score(0, w) == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ValueError, match="reach of 3"):
        scores.score(2, w)
