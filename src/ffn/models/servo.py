"""The industrial servo's own parameters, as its controller documents them (Fig. 1).

A P position loop (gain Kp) around a PI velocity loop (gain Kv, integral time Ti) whose output
is scaled by the torque constant Ktau. The paper gives Ktau in N·m/(rad/s^2): it is the
servo's nominal inertia, so that the velocity loop has the bandwidth Kv.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ffn._validate import vector
from ffn.errors import ParameterError

__all__ = ["ServoGains", "integral_time_for_time_constant", "slow_time_constant"]


@dataclass(frozen=True, eq=False)
class ServoGains:
    """Gains of the P-PI cascade, per joint, in SI joint units.

    Attributes:
        kp: position loop gain Kp [1/s].
        kv: velocity loop gain Kv [1/s].
        ktau: torque constant Ktau, the servo's nominal inertia [kg·m^2 = N·m·s^2/rad].
        ti: integral time of the velocity loop Ti [s].
        monitor_scale: joint torque per torque-monitor unit [N·m/unit].

    """

    kp: np.ndarray
    kv: np.ndarray
    ktau: np.ndarray
    ti: np.ndarray
    monitor_scale: np.ndarray

    @classmethod
    def create(
        cls,
        kp: npt.ArrayLike,
        kv: npt.ArrayLike,
        ktau: npt.ArrayLike,
        ti: npt.ArrayLike,
        monitor_scale: npt.ArrayLike,
        n: int,
    ) -> ServoGains:
        """Validated constructor: every gain finite and > 0, one value per joint."""
        return cls(
            vector("Kp", kp, n, positive=True),
            vector("Kv", kv, n, positive=True),
            vector("Ktau", ktau, n, positive=True),
            vector("Ti", ti, n, positive=True),
            vector("monitor_scale", monitor_scale, n, positive=True),
        )

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.kp.shape[0])


def _cubic(kp: float, kv: float, ti: float, beta: float) -> np.ndarray:
    # Closed loop of one joint whose inertia equals Ktau, with damping beta = B / Ktau:
    # s^3 + (Kv + beta) s^2 + Kv (Kp + 1/Ti) s + Kv Kp / Ti = 0.
    return np.array([1.0, kv + beta, kv * (kp + 1.0 / ti), kv * kp / ti])


def slow_time_constant(
    kp: npt.ArrayLike, kv: npt.ArrayLike, ti: npt.ArrayLike, damping: npt.ArrayLike = 0.0
) -> np.ndarray:
    """Slowest closed-loop time constant [s] of the P-PI loop, per joint, from its linear model.

    The joint is taken as a rigid inertia equal to Ktau with viscous damping ``damping`` =
    B / Ktau [1/s] (the joint friction's slope at rest over the nominal inertia); the result
    is -1/s of the root of the characteristic cubic closest to zero. This is the T of
    eq. (11). Where heavy damping makes the slow roots a complex pair, T is -1/Re(s) of
    that pair.
    """
    kp_, kv_, ti_, b_ = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (kp, kv, ti, damping))
    )
    out = np.empty(kp_.shape)
    for i, (p, v, t, b) in enumerate(
        zip(kp_.ravel(), kv_.ravel(), ti_.ravel(), b_.ravel(), strict=True)
    ):
        roots = np.roots(_cubic(p, v, t, b))
        # the slowest decay: a real root, or a complex pair where friction dominates
        out.flat[i] = -1.0 / roots.real.max()
    return out


def integral_time_for_time_constant(
    kp: npt.ArrayLike,
    kv: npt.ArrayLike,
    time_constant: npt.ArrayLike,
    damping: npt.ArrayLike = 0.0,
) -> np.ndarray:
    """Integral time Ti [s] that gives the P-PI loop the slow time constant T [s] of eq. (11).

    Puts s = -1/T into the characteristic cubic of :func:`slow_time_constant` (with the same
    ``damping`` = B / Ktau [1/s]), which is linear in 1/Ti.
    """
    kp_, kv_, tc, b_ = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (kp, kv, time_constant, damping))
    )
    if np.any(tc <= 0) or np.any(kp_ <= 0) or np.any(kv_ <= 0):
        raise ParameterError(
            f"Kp, Kv and T must be > 0, got Kp={kp_.tolist()}, Kv={kv_.tolist()}, T={tc.tolist()}"
        )
    s = -1.0 / tc
    if np.any(s + kp_ <= 0):
        raise ParameterError(
            f"no integral time gives T={tc.tolist()} s with Kp={kp_.tolist()}: T must exceed 1/Kp"
        )
    inv_ti = -(s**3 + (kv_ + b_) * s**2 + kv_ * kp_ * s) / (kv_ * (s + kp_))
    ti = 1.0 / inv_ti
    if np.any(inv_ti <= 0) or not np.allclose(slow_time_constant(kp_, kv_, ti, b_), tc, rtol=1e-6):
        raise ParameterError(
            f"T={tc.tolist()} s is not the slowest mode for any integral time with "
            f"Kp={kp_.tolist()}, Kv={kv_.tolist()}: choose T well above 1/Kp"
        )
    return np.asarray(ti)
