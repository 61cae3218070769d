"""Excitation motions for dynamic identification: finite Fourier series, planned on the arm.

Each joint follows

    q_j(t) = c_j + sum_l [a_jl sin(l w t) + b_jl (cos(l w t) - 1)],   l = 1..L,

a periodic motion (Swevers, Ganseman, Tukel, De Schutter, Van Brussel, "Optimal robot
excitation and identification", IEEE T-RA 13(5), 1997) that starts and ends at c_j. Its
first harmonic is fixed by the others so that the motion also starts and ends at rest,
sum_l l a_jl = 0 and sum_l l^2 b_jl = 0: it can follow a hold without a jump in velocity or
acceleration. The planner chooses the harmonics' amplitudes to minimise the condition number
of the stacked base regressor (scipy's L-BFGS-B from seeded starts), and keeps the motion
inside its limits by construction: each joint's series is scaled so that its position,
speed and acceleration peaks, on a dense grid of the period, just meet the joint's bounds.
The floor is a penalty during the search and a hard check after: every frame that moves
keeps its origin above the floor margin (a frame already below it, such as one on the base,
may not go lower). Self-collision is not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.optimize

from ffn.errors import ParameterError
from ffn.ident.dynamic_regressor import DynamicRegressor

__all__ = ["ExcitationBounds", "FourierTrajectory", "PlannedExcitation", "plan_excitation"]

#: Points per period of the dense grid on which limits and the floor are checked. Chosen:
#: at 8 harmonics the peak between two points is under 0.2 % above the grid's.
_DENSE = 800
#: Share of each bound the scaled motion may use (chosen: the 0.2 % above, with margin).
_FILL = 0.99
#: Weight of the floor penalty per metre of intrusion, against log(condition number).
_FLOOR_WEIGHT = 1e3


@dataclass(frozen=True, eq=False)
class FourierTrajectory:
    """A finite Fourier series per joint, starting and ending at rest at ``center``.

    Attributes:
        center: the start and end posture c [rad], (n,).
        sine: a [rad], (n, L).
        cosine: b [rad], (n, L).
        frequency_hz: the base frequency w / 2 pi [Hz]; the motion lasts one period.

    """

    center: np.ndarray
    sine: np.ndarray
    cosine: np.ndarray
    frequency_hz: float

    @property
    def duration_s(self) -> float:
        """One period [s]."""
        return 1.0 / self.frequency_hz

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s^2] at times ``t``, (K, n)."""
        return self.evaluate(_basis(t, self.frequency_hz, self.sine.shape[1]))

    def evaluate(
        self, basis: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`state` on a precomputed basis (sin, cos, l w) of its times."""
        s, c, lw = basis
        q = self.center + s @ self.sine.T + (c - 1.0) @ self.cosine.T
        dq = (c * lw) @ self.sine.T - (s * lw) @ self.cosine.T
        ddq = -(s * lw**2) @ self.sine.T - (c * lw**2) @ self.cosine.T
        return q, dq, ddq


def _basis(
    t: np.ndarray, frequency_hz: float, harmonics: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lw = 2.0 * math.pi * frequency_hz * np.arange(1, harmonics + 1)
    phase = np.outer(np.asarray(t, dtype=float), lw)
    return np.sin(phase), np.cos(phase), lw


@dataclass(frozen=True, eq=False)
class ExcitationBounds:
    """What an excitation motion may do, per joint.

    Attributes:
        lower: lowest position [rad].
        upper: highest position [rad].
        velocity: largest speed [rad/s].
        acceleration: largest acceleration [rad/s^2].
        floor_m: the floor's height plus the margin kept above it [m] (world z; -inf: no
            floor).

    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    floor_m: float


@dataclass(frozen=True, eq=False)
class PlannedExcitation:
    """A planned motion and the figures it was chosen on.

    Attributes:
        trajectory: the motion.
        condition_number: of the stacked base regressor (rows weighted) on the plan.
        start_condition_number: the same for the best seeded start, before the search.
        floor_clearance_m: lowest height above the floor margin of a frame that starts above
            it [m] (>= 0; the frames below it at the start, on the base, keep their height).
        peak_ratio: largest |q - bound|, speed and acceleration use of any bound, (3,).

    """

    trajectory: FourierTrajectory
    condition_number: float
    start_condition_number: float
    floor_clearance_m: float
    peak_ratio: np.ndarray


class _Planner:
    def __init__(
        self,
        regressor: DynamicRegressor,
        center: np.ndarray,
        bounds: ExcitationBounds,
        harmonics: int,
        frequency_hz: float,
        samples: int,
        row_weights: np.ndarray,
    ) -> None:
        self.reg, self.center, self.bounds = regressor, center, bounds
        self.n, self.harmonics, self.frequency_hz = center.shape[0], harmonics, frequency_hz
        period = 1.0 / frequency_hz
        self.t_dense = np.linspace(0.0, period, _DENSE, endpoint=False)
        self.t_sparse = np.linspace(0.0, period, samples, endpoint=False)
        self.dense = _basis(self.t_dense, frequency_hz, harmonics)
        self.sparse = _basis(self.t_sparse, frequency_hz, harmonics)
        self.floor_check = _basis(self.t_sparse[::2], frequency_hz, harmonics)
        self.weights = np.tile(row_weights, samples)
        model = regressor.model
        self.model, self.data = model, model.createData()
        self.frames = [i for i, f in enumerate(model.frames) if f.parentJoint > 0]
        z0 = self._heights(center[None, :])[0, :]
        # a frame below the margin at the start (on the base) may not go lower than it is
        self.floor = np.minimum(bounds.floor_m, np.asarray(z0) - 1e-9)
        self.above = np.asarray(z0) > bounds.floor_m  # the frames the margin applies to

    def _heights(self, qs: np.ndarray) -> np.ndarray:
        out = np.empty((qs.shape[0], len(self.frames)))
        for k, q in enumerate(qs):
            pin.framesForwardKinematics(self.model, self.data, q)
            out[k] = [self.data.oMf[i].translation[2] for i in self.frames]
        return out

    def trajectory(self, x: np.ndarray) -> FourierTrajectory:
        """The motion of the free amplitudes ``x``, scaled onto its bounds."""
        n, h = self.n, self.harmonics
        free = x.reshape(2, n, h - 1)
        order = np.arange(2, h + 1)
        sine = np.column_stack([-(free[0] @ order), free[0]])
        cosine = np.column_stack([-(free[1] @ order**2), free[1]])
        unit = FourierTrajectory(self.center, sine, cosine, self.frequency_hz)
        q, dq, ddq = unit.evaluate(self.dense)
        b = self.bounds
        dev = q - self.center
        with np.errstate(divide="ignore"):
            ratio = np.max(
                np.vstack(
                    [
                        dev.max(axis=0) / (b.upper - self.center),
                        -dev.min(axis=0) / (self.center - b.lower),
                        np.abs(dq).max(axis=0) / b.velocity,
                        np.abs(ddq).max(axis=0) / b.acceleration,
                    ]
                ),
                axis=0,
            )
        scale = np.where(ratio > 0, _FILL / np.maximum(ratio, 1e-300), 0.0)
        return FourierTrajectory(
            self.center, sine * scale[:, None], cosine * scale[:, None], self.frequency_hz
        )

    def condition(self, traj: FourierTrajectory) -> float:
        q, dq, ddq = traj.evaluate(self.sparse)
        w = self.reg.rows(q, dq, ddq) * self.weights[:, None]
        # from the Gram matrix: a small symmetric eigenproblem, where an SVD of the tall
        # matrix costs a hundred times more with a threaded BLAS on a busy machine
        ev = np.linalg.eigvalsh(w.T @ w)
        return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    def intrusion(
        self, traj: FourierTrajectory, basis: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> float:
        if not self.frames:
            return 0.0
        q, _, _ = traj.evaluate(basis)
        return float(np.maximum(self.floor - self._heights(q), 0.0).max())

    def cost(self, x: np.ndarray) -> float:
        traj = self.trajectory(x)
        cond = self.condition(traj)
        penalty = _FLOOR_WEIGHT * self.intrusion(traj, self.floor_check)
        return (math.log(cond) if math.isfinite(cond) else 1e3) + penalty


def plan_excitation(
    regressor: DynamicRegressor,
    center: np.ndarray,
    bounds: ExcitationBounds,
    *,
    harmonics: int,
    frequency_hz: float,
    samples: int,
    row_weights: np.ndarray,
    starts: int,
    iterations: int,
    seed: int,
) -> PlannedExcitation:
    """Plan one excitation motion (module docstring).

    Args:
        regressor: the base regressor whose condition number is minimised.
        center: start and end posture [rad]; it must be inside the bounds and clear of the
            floor.
        bounds: the joints' bounds and the floor.
        harmonics: L, at least 2.
        frequency_hz: base frequency [Hz] (the motion lasts 1 / frequency_hz).
        samples: states per period on which the condition number is evaluated.
        row_weights: weight of each joint's rows (1 / that joint's torque scale).
        starts: seeded random starts; the best is searched from.
        iterations: L-BFGS-B iterations (0: the best start as it is).
        seed: seed of the starts.

    """
    c = np.asarray(center, dtype=float)
    if harmonics < 2:
        raise ParameterError(f"harmonics must be >= 2, got {harmonics}")
    if np.any(c <= bounds.lower) or np.any(c >= bounds.upper):
        raise ParameterError(
            f"the excitation's center {c.tolist()} must lie inside its bounds "
            f"[{bounds.lower.tolist()}, {bounds.upper.tolist()}]"
        )
    planner = _Planner(
        regressor, c, bounds, harmonics, frequency_hz, samples, np.asarray(row_weights)
    )
    rng = np.random.default_rng(seed)
    size = 2 * c.shape[0] * (harmonics - 1)
    candidates = [rng.standard_normal(size) for _ in range(max(1, starts))]
    costs = [planner.cost(x) for x in candidates]
    x0 = candidates[int(np.argmin(costs))]
    start_cond = planner.condition(planner.trajectory(x0))
    x = x0
    if iterations > 0:
        sol = scipy.optimize.minimize(
            planner.cost, x0, method="L-BFGS-B", options={"maxiter": iterations}
        )
        x = sol.x if sol.fun <= min(costs) else x0
    traj = _clear_floor(planner, planner.trajectory(x))
    q, dq, ddq = traj.evaluate(planner.dense)
    dev = q - c
    b = bounds
    peak = np.array(
        [
            max(
                float((dev / (b.upper - c)).max()),
                float((-dev / (c - b.lower)).max()),
            ),
            float((np.abs(dq) / b.velocity).max()),
            float((np.abs(ddq) / b.acceleration).max()),
        ]
    )
    above = planner.above
    clearance = (
        float((planner._heights(q)[:, above] - bounds.floor_m).min()) if above.any() else math.inf
    )
    return PlannedExcitation(traj, planner.condition(traj), start_cond, clearance, peak)


def _clear_floor(planner: _Planner, traj: FourierTrajectory) -> FourierTrajectory:
    """Shrink the motion towards its center until no moving frame dips below the floor."""
    for _ in range(60):
        if planner.intrusion(traj, planner.dense) <= 0.0:
            return traj
        traj = FourierTrajectory(traj.center, 0.9 * traj.sine, 0.9 * traj.cosine, traj.frequency_hz)
    raise ParameterError(
        "no excitation motion clears the floor around the center "
        f"{traj.center.tolist()}: move the center up or lower the floor margin"
    )
