"""The faithful law's steady step in two compiled calls, around Pinocchio's regressor.

:func:`faithful_enter` takes the step from its inputs to the friction's tanh at the coming
period's middle (LawBase's input test, faithful_begin, the linear part, tanh);
:func:`faithful_leave` from the gravity regressor Y(q) to the reference (Y pi,
faithful_middle, faithful_shape, tanh, faithful_finish, the sum of squares LawBase tests
the result by). Between them, Python only calls Pinocchio (ffn.control.faithful). They
replace eight compiled calls and NumPy calls (ffn.control.kernels' step and LawBase's
tests) for a steady step with eq. (3)'s friction; the start and another friction model keep
that path.

What they compute differently from it, in the last bits only:

- the matrix products sum each row's products left to right in column order, leaving out
  the linear part's zeros between joints and the zeros of the gravity parameters (adding
  a zero product leaves such a sum as it is); NumPy's BLAS sums in its own blocks, with
  fused multiply-adds. Either is within gamma_m sum|a_i x_i| of the exact sum;
- ``tanh`` is the C library's (numba calls it, as Python's math.tanh does), NumPy's is
  its own vectorised one: each within 2 ulp of the exact value (1.97 and 1.17 measured
  here on 200000 arguments), so within 4 ulp of each other (3 measured).

Everything else is faithful_middle's, faithful_shape's and faithful_finish's own code: the
same operations in the same order (ffn.control.kernels). tests/test_perf_equivalence.py
replays the law against the readable NumPy step with these two primitives, bit for bit,
and checks the primitives against NumPy's within their round-off bounds.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import uint64 as _u

from ffn._compiled import entry
from ffn.control.kernels import (
    _COEF,
    _EXTRA,
    _FZ,
    _GY,
    _LIN,
    _N,
    _NPI,
    _OROWS,
    _OUT,
    _PI,
    _PICOLS,
    _SROWS,
    _STATE,
    _T1,
    _T2,
    _X,
    _faithful_begin,
    _faithful_finish,
    _faithful_middle,
    _faithful_shape,
    _inputs_within,
)

__all__ = ["faithful_enter", "faithful_leave"]


@numba.njit("float64(float64, float64)", cache=True)
def _sign_like(v: float, inv_band: float) -> float:  # pragma: no cover - compiled
    """tanh(v inv_band), or with ``inv_band`` 0 NumPy's sign (0 at +-0, NaN at NaN)."""
    if inv_band != 0.0:
        return math.tanh(v * inv_band)
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else (0.0 if v == 0.0 else v))


@numba.njit(
    "boolean(float64[::1], int64[::1], float64[:], float64[:], float64[:], float64[::1], float64)",
    cache=True,
)
def _faithful_enter(  # pragma: no cover - compiled
    buf: np.ndarray,
    idx: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau_monitor: np.ndarray,
    inv_limit: np.ndarray,
    inv_band: float,
) -> bool:
    """The inputs into the state, the linear part, and tanh of the friction velocities.

    First ffn.control.kernels' ``inputs_within`` test of the inputs (``inv_limit``: one
    over the monitor's limits, zeros to skip its part): False, and nothing done, if it
    fails.
    Row r n + j of the linear part is joint j's: the sum over the state rows s, in order, of
    its entry there times the state's row s at joint j (FaithfulBuffer.set_linear).
    """
    if not _inputs_within(q, dq, tau_monitor, inv_limit):
        return False
    _faithful_begin(buf, idx, q, dq, tau_monitor)
    # unsigned indices: numba then skips the negative index's wrap-around (a third of the time)
    n, st, out, lin = _u(idx[_N]), _u(idx[_STATE]), _u(idx[_OUT]), _u(idx[_LIN])
    srows = _u(idx[_SROWS])
    for r in range(_u(idx[_OROWS])):
        for j in range(n):
            a, i = lin + (r * n + j) * srows, st + j
            s = 0.0
            for k in range(srows):
                s += buf[a + k] * buf[i + k * n]
            buf[out + r * n + j] = s
    t2 = _u(idx[_T2])
    for j in range(n + n):
        buf[t2 + j] = _sign_like(buf[out + j], inv_band)
    return True


@numba.njit(
    "float64(float64[::1], int64[::1], float64[:, :], float64[::1], float64, float64, "
    "float64, int64, int64, float64)",
    cache=True,
)
def _faithful_leave(  # pragma: no cover - compiled
    buf: np.ndarray,
    idx: np.ndarray,
    regressor: np.ndarray,
    qd: np.ndarray,
    one_cd: float,
    one_cg: float,
    force_gain: float,
    flags: int,
    shape: int,
    inv_band: float,
) -> float:
    """Y pi from the regressor, then faithful_middle, _shape, the tanh, _finish into ``qd``.

    ``flags``: faithful_middle's, without 8 (eq. (3)'s friction here); ``shape``:
    faithful_shape's flags. Y pi sums each row in column order. Returns sum(qd^2), finite
    only if every qd is (LawBase's test of the result).
    """
    n, gy, pi, npi, cols = idx[_N], _u(idx[_GY]), _u(idx[_PI]), _u(idx[_NPI]), _u(idx[_PICOLS])
    for j in range(_u(n)):
        s = 0.0
        for c in range(npi):  # a zero of pi adds +-0: skipped, the sum is the same
            s += regressor[j, _u(idx[cols + c])] * buf[pi + c]
        buf[gy + j] = s
    extra = buf[idx[_EXTRA] : idx[_EXTRA] + 2 * n]
    own_gain = 0.0 if shape & 2 else force_gain
    _faithful_middle(buf, idx, extra, one_cd, one_cg, own_gain, flags, inv_band)
    if shape:
        fz = buf[idx[_FZ] : idx[_FZ] + 4 * n]
        coef = buf[idx[_COEF] : idx[_COEF] + 10 + n]
        _faithful_shape(buf, idx, fz, coef, force_gain, shape, inv_band)
    x, t1 = idx[_X], idx[_T1]
    unit = 1.0 if inv_band != 0.0 else 0.0  # x is scaled by inv_band already
    for j in range(n):
        buf[t1 + j] = _sign_like(buf[x + j], unit)
    _faithful_finish(buf, idx, one_cd, qd, False)
    squares = 0.0
    for j in range(n):
        squares += qd[j] * qd[j]
    return squares


# entry points without numba's dispatch (ffn._compiled): only FaithfulLaw calls these
faithful_enter = entry(_faithful_enter)
faithful_leave = entry(_faithful_leave)
