"""The simulator's per-servo-step arithmetic, compiled: the same operations, in the same order.

A servo step of the simulated arm is a dozen NumPy operations on n-vectors around one
Pinocchio call, and each costs more in dispatch than in arithmetic (docs/performance.md).
These kernels (numba) do the elementwise work of the P-PI servo and of the Pinocchio
backend's step in one call each, operation for operation as the NumPy form they replace,
so the results are the same to the bit (IEEE products and sums, no fused multiply-adds, no
``fastmath``); ``tanh`` stays in NumPy, whose vectorised implementation numba does not share.
"""

from __future__ import annotations

import numba
import numpy as np

from ffn._compiled import entry

__all__ = ["FLOAT", "integrate", "is_vector", "net_torque", "ppi_torque"]


_VECTOR = "float64[:]"


@numba.njit(
    f"void({', '.join([_VECTOR] * 4)}, float64[:, ::1], float64[::1], float64[::1])", cache=True
)
def _ppi_torque(  # pragma: no cover - compiled
    qd: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    z: np.ndarray,
    gains: np.ndarray,
    tau: np.ndarray,
    z_next: np.ndarray,
) -> None:
    """Fig. 1's torque Ktau Kv (Kp (qd - q) - dq + z) into ``tau``, the integral state after it.

    ``gains`` rows: Kp, Ktau Kv, servo period / Ti.
    """
    for j in range(q.shape[0]):
        e_v = gains[0, j] * (qd[j] - q[j]) - dq[j]
        tau[j] = gains[1, j] * (e_v + z[j])
        z_next[j] = z[j] + gains[2, j] * e_v


@numba.njit(
    "void(float64[:], float64[::1], float64[:], float64[:, ::1], float64[:], boolean, "
    "float64[::1])",
    cache=True,
)
def _net_torque(  # pragma: no cover - compiled
    tau_motor: np.ndarray,
    sgn: np.ndarray,
    v: np.ndarray,
    constants: np.ndarray,
    tau_external: np.ndarray,
    external: bool,
    tau: np.ndarray,
) -> None:
    """tau_motor - (mu sgn + D v) - b (+ tau_external): the torque the dynamics see.

    ``constants`` rows: Coulomb mu, viscous D, offset b; ``sgn`` is tanh(v / band) (or the
    exact sign).
    """
    for j in range(v.shape[0]):
        t = tau_motor[j] - (sgn[j] * constants[0, j] + constants[1, j] * v[j])
        t -= constants[2, j]
        if external:
            t += tau_external[j]
        tau[j] = t


@numba.njit(
    "void(float64[:], float64[:], float64[:], float64, float64[::1], float64[::1])", cache=True
)
def _integrate(  # pragma: no cover - compiled
    q: np.ndarray,
    v: np.ndarray,
    acc: np.ndarray,
    dt: float,
    q_next: np.ndarray,
    v_next: np.ndarray,
) -> None:
    """Semi-implicit Euler: v + dt acc into ``v_next``, then q + dt v_next into ``q_next``."""
    for j in range(q.shape[0]):
        w = v[j] + dt * acc[j]
        v_next[j] = w
        q_next[j] = q[j] + dt * w


#: The kernels' one dtype (``x.dtype is FLOAT`` tells a float64 array).
FLOAT = np.dtype(float)


def is_vector(x: object, n: int) -> bool:
    """Whether ``x`` is a float64 ndarray of shape (n,): what the kernels may be given."""
    return type(x) is np.ndarray and x.dtype is FLOAT and x.shape == (n,)


# entry points without numba's dispatch: callers pass float64 vectors of the arm's length
# only (:func:`is_vector` tells), and fall back to NumPy otherwise
ppi_torque = entry(_ppi_torque)
net_torque = entry(_net_torque)
integrate = entry(_integrate)
