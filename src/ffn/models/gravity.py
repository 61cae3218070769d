"""Gravity model of eq. (10)-(11): g(q) = C(q) a + b, and the servo's transient.

The regressor C(q) comes from the URDF's kinematics alone. Pinocchio's joint torque regressor
at zero velocity and acceleration gives g(q) = Y(q) pi, where pi holds ten inertial parameters
per body; under gravity only the mass and first moments (m, m c_x, m c_y, m c_z) act. The
columns that never act are dropped and the linearly dependent ones folded into a base set
with a pivoted QR over random postures, so that C(q) has full column rank. Nothing here
reads a mass or an inertia: the model's inertial values never enter Y(q).

C(q) is divided by the magnitude of gravity, so that it is dimensionless (cosines and sines
for a planar arm) and each base parameter a is a torque [N·m]: for the MK3S, C(q) is the
paper's matrix of section 2.4 and a, divided by the monitor scale, is the paper's a.
A robot may declare base parameters that its design makes zero (``assume_zero``: the paper's
C(q) has no sine columns, i.e. each link's centre of mass lies on the line through its
joints); they are left out of C(q).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import scipy.linalg

from ffn._validate import frozen, scalar, vector
from ffn.errors import ParameterError

__all__ = ["GravityModel", "GravityRegressor", "GravityTransient"]

_PARAM_NAMES = ("m", "m*cx", "m*cy", "m*cz")
#: Postures sampled to find the base parameters. Chosen: 40 random postures give a stacked
#: matrix with many more rows than the 4 x (number of bodies) columns for every registry arm.
_N_SAMPLES = 40
#: Relative threshold below which a column or a pivot counts as zero (chosen, well above
#: round-off of the regressor, well below any physical contribution).
_RANK_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class GravityRegressor:
    """Base gravity regressor C(q) of an arm, from its kinematics only.

    Attributes:
        model: the Pinocchio model (only its kinematic tree and gravity vector are used).
        columns: indices of the independent columns of Pinocchio's full regressor.
        combination: maps full-regressor parameters to base parameters, a = combination @ pi.
        names: a readable name for each base parameter.

    """

    model: pin.Model
    columns: np.ndarray
    combination: np.ndarray
    names: tuple[str, ...]
    _data: pin.Data = field(repr=False)
    _zero: np.ndarray = field(repr=False)
    _g0: float = field(repr=False, default=1.0)

    @classmethod
    def from_model(
        cls, model: pin.Model, seed: int = 0, assume_zero: tuple[str, ...] = ()
    ) -> GravityRegressor:
        """Build the base regressor of ``model`` from random postures (seeded).

        Args:
            model: the arm's Pinocchio model (kinematics and gravity vector only).
            seed: seed of the random postures.
            assume_zero: names of base parameters taken as zero by design (left out).

        """
        g0 = float(np.linalg.norm(model.gravity.linear))
        if not g0 > 0:
            raise ParameterError(f"the model's gravity must be non-zero, got {g0} m/s^2")
        rng = np.random.default_rng(seed)
        data = model.createData()
        nv = model.nv
        zero = np.zeros(nv)
        lower, upper = _finite_limits(model)
        rows = []
        for _ in range(_N_SAMPLES):
            q = rng.uniform(lower, upper)
            rows.append(
                np.array(pin.computeJointTorqueRegressor(model, data, q, zero, zero), copy=True)
            )
        stacked = np.vstack(rows)
        static = np.array(
            [10 * j + k for j in range(model.njoints - 1) for k in range(4)], dtype=int
        )
        w = stacked[:, static]
        scale = np.abs(w).max()
        acting = np.linalg.norm(w, axis=0) > _RANK_TOL * max(scale, 1.0) * np.sqrt(w.shape[0])
        w = w[:, acting]
        static = static[acting]
        _, r, perm = scipy.linalg.qr(w, mode="economic", pivoting=True)
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > _RANK_TOL * diag[0])) if diag.size else 0
        independent = np.sort(perm[:rank])
        dependent = np.setdiff1d(np.arange(w.shape[1]), independent)
        w1 = w[:, independent]
        beta = np.linalg.lstsq(w1, w[:, dependent], rcond=None)[0] if dependent.size else None
        n_full = 10 * (model.njoints - 1)
        combination = np.zeros((rank, n_full))
        combination[np.arange(rank), static[independent]] = 1.0
        if beta is not None:
            combination[:, static[dependent]] += beta
        names = tuple(
            f"{_PARAM_NAMES[int(c) % 10]}[{model.names[int(c) // 10 + 1]}]"
            for c in static[independent]
        )
        unknown = sorted(set(assume_zero) - set(names))
        if unknown:
            raise ParameterError(
                f"assume_zero names {unknown} are not base gravity parameters; "
                f"known: {', '.join(names)}"
            )
        keep = np.array([nm not in assume_zero for nm in names], dtype=bool)
        return cls(
            model,
            frozen(static[independent][keep]),
            frozen(g0 * combination[keep]),
            tuple(nm for nm, k in zip(names, keep, strict=True) if k),
            data,
            frozen(np.zeros(nv)),
            g0,
        )

    @property
    def n_base(self) -> int:
        """Number of base gravity parameters (length of a)."""
        return int(self.columns.shape[0])

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.model.nq)

    def full(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's full regressor Y(q) at zero velocity and acceleration (a view)."""
        zero = self._zero
        return pin.computeJointTorqueRegressor(self.model, self._data, q, zero, zero)

    def __call__(self, q: npt.ArrayLike) -> np.ndarray:
        """C(q) of eq. (10), shape (n, n_base), dimensionless."""
        qv = vector("q", q, self.nq)
        return np.array(self.full(qv)[:, self.columns]) / self._g0

    def base_parameters(self, dynamic_parameters: np.ndarray) -> np.ndarray:
        """Base parameters a [N·m] from the full inertial parameter vector (simulation truth)."""
        return np.asarray(self.combination @ dynamic_parameters)

    def expand(self, a: np.ndarray) -> np.ndarray:
        """A full parameter vector pi with g(q) = Y(q) pi equal to C(q) a (for fast evaluation)."""
        pi = np.zeros(self.combination.shape[1])
        pi[self.columns] = np.asarray(a) / self._g0
        return pi


@dataclass(frozen=True, eq=False)
class GravityModel:
    """The gravity estimate of eq. (10), g(q) = C(q) a + b, in joint units [N·m].

    Attributes:
        regressor: the base regressor C(q).
        a: base parameters [N·m per regressor unit].
        b: constant offset per joint [N·m].
        time_constants: T of the servo's transient, eq. (11), per joint [s]; None when the
            estimate has none (then tau_g = g(q)).

    """

    regressor: GravityRegressor
    a: np.ndarray
    b: np.ndarray
    time_constants: np.ndarray | None
    _pi: np.ndarray = field(repr=False)

    @classmethod
    def create(
        cls,
        regressor: GravityRegressor,
        a: npt.ArrayLike,
        b: npt.ArrayLike,
        time_constants: npt.ArrayLike | None = None,
    ) -> GravityModel:
        """Validated constructor."""
        av = vector("gravity parameters a", a, regressor.n_base)
        bv = vector("gravity offset b", b, regressor.nq)
        tc = (
            None
            if time_constants is None
            else vector("gravity time constants T", time_constants, regressor.nq, positive=True)
        )
        return cls(regressor, av, bv, tc, frozen(regressor.expand(av)))

    def torque(self, q: np.ndarray) -> np.ndarray:
        """Estimated gravity torque C(q) a + b [N·m] (eq. (10))."""
        tau = self.regressor.full(q) @ self._pi
        tau += self.b
        return tau


class GravityTransient:
    """The gravity compensation torque of eq. (11), tau_g = (I - e^{At}) g(q).

    Read as the servo integrator's first-order lag with time constant T_i behind the gravity
    torque of the posture the arm is in: after a posture change tau_g approaches the new g(q)
    as 1 - exp(-t / T_i). Discretised with the exact decay factor exp(-period / T_i) per
    controller period, each step moving towards the g(q) of the current sample. The state
    starts at the gravity torque of the first posture (the servo has settled there
    before the forcefree mode starts).
    """

    def __init__(self, time_constants: npt.ArrayLike, period_s: float, n: int) -> None:
        self.time_constants = vector("gravity time constants T", time_constants, n, positive=True)
        self.period_s = scalar("period_s", period_s, positive=True)
        self._alpha = 1.0 - np.exp(-self.period_s / self.time_constants)
        self._state: np.ndarray | None = None

    def reset(self, g0: np.ndarray | None = None) -> None:
        """Forget the state; with ``g0`` start settled at that torque."""
        self._state = None if g0 is None else np.array(g0, dtype=float)

    def update(self, g: np.ndarray) -> np.ndarray:
        """Advance one period towards ``g`` and return tau_g [N·m]."""
        if self._state is None:
            self._state = np.array(g, dtype=float)
        else:
            step = g - self._state
            step *= self._alpha
            self._state += step
        return self._state


def _finite_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    bad = ~np.isfinite(lower) | ~np.isfinite(upper) | (upper <= lower) | (upper - lower > 2 * np.pi)
    lower[bad] = -np.pi
    upper[bad] = np.pi
    if model.nq != model.nv:
        raise ParameterError(
            f"only arms whose joints all have one coordinate are supported (nq == nv), "
            f"got nq={model.nq}, nv={model.nv}"
        )
    return lower, upper
