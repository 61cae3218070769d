"""Identified dynamics as a law and a file hold them: a Pinocchio model of identified inertias.

:class:`IdentifiedDynamics` is what ``law="faithful-identified"`` needs: the arm's URDF
kinematics with every body's ten inertial parameters and every joint's armature replaced by
the physically consistent vector that identification found (:mod:`ffn.ident.consistency`),
so that one RNEA call gives H(q) qdd + h(q, dq) of the identified arm. The base parameters
and their standard errors travel with it, for the model file and for people. Nothing in it
comes from the URDF's masses or inertias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ffn._validate import frozen
from ffn.errors import ConfigurationError

__all__ = ["IdentifiedDynamics"]

#: Smallest eigenvalue of a body's pseudo-inertia, relative to its mass, accepted as
#: physical when a file is read (chosen: round-off of a JSON round trip, far below any link).
_PHYSICAL_TOL = -1e-9


@dataclass(frozen=True, eq=False)
class IdentifiedDynamics:
    """The arm's identified inertial parameters, as a Pinocchio model and as base parameters.

    Attributes:
        model: the arm's kinematics with the identified inertias and armature (its gravity
            vector is the robot's; a law zeroes it where it wants H qdd + h alone).
        full: [pi (ten per body, Pinocchio's order: m, m c, inertia about the joint frame),
            Ia (one per joint)], physically consistent.
        names: the base parameters' names.
        beta: the base parameters of ``full`` [SI].
        beta_ls: the least-squares base parameters, before the consistency projection [SI].
        beta_std: standard errors of ``beta_ls`` [SI].
        method: how they were found (a sentence for people).
        heldout_torque_error_pct: the held-out torque prediction error, % of the torque
            range (:class:`~ffn.ident.dynamics.DynamicIdentification`), or NaN.
        condition_number: of the weighted regressor of the fit data, or NaN.
        home: the posture the identification's motions were centred on (the robot's
            home) [rad], or None; a model file takes it from the robot it is read for.

    """

    model: pin.Model
    full: np.ndarray
    names: tuple[str, ...]
    beta: np.ndarray
    beta_ls: np.ndarray
    beta_std: np.ndarray
    method: str = "identified"
    heldout_torque_error_pct: float = math.nan
    condition_number: float = math.nan
    home: np.ndarray | None = None

    @classmethod
    def create(
        cls,
        template: pin.Model,
        full: npt.ArrayLike,
        names: tuple[str, ...],
        beta: npt.ArrayLike,
        beta_ls: npt.ArrayLike,
        beta_std: npt.ArrayLike,
        **info: Any,
    ) -> IdentifiedDynamics:
        """The record, with ``template``'s kinematics and the inertias of ``full``."""
        vec = np.array(full, dtype=float)
        bodies = template.njoints - 1
        if vec.shape != (10 * bodies + template.nv,) or not np.all(np.isfinite(vec)):
            raise ConfigurationError(
                f"identified dynamics need {10 * bodies + template.nv} finite values "
                f"(ten per body, one armature per joint), got shape {vec.shape}"
            )
        model = pin.Model(template)
        for j in range(bodies):
            model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(vec[10 * j : 10 * j + 10])
        model.armature = np.array(vec[10 * bodies :])
        b, b_ls, b_std = (frozen(np.array(x, dtype=float)) for x in (beta, beta_ls, beta_std))
        return cls(model, frozen(vec), tuple(names), b, b_ls, b_std, **info)

    @property
    def armature(self) -> np.ndarray:
        """The identified armature per joint [kg·m^2]."""
        return np.array(self.model.armature)

    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """H(q) of the identified arm [kg·m^2] (armature included)."""
        data = self.model.createData()
        return np.array(pin.crba(self.model, data, np.asarray(q, dtype=float)))

    def as_doc(self) -> dict[str, Any]:
        """The model file's ``"dynamics"`` table (SI)."""
        return {
            "method": self.method,
            "bodies": [str(self.model.names[j]) for j in range(1, self.model.njoints)],
            "full": self.full.tolist(),
            "parameters": list(self.names),
            "beta": self.beta.tolist(),
            "beta_ls": self.beta_ls.tolist(),
            "beta_std": self.beta_std.tolist(),
            "heldout_torque_error_pct": _number_or_none(self.heldout_torque_error_pct),
            "condition_number": _number_or_none(self.condition_number),
        }

    @classmethod
    def from_doc(cls, table: object, template: pin.Model, path: Path) -> IdentifiedDynamics:
        """Read a ``"dynamics"`` table for an arm of ``template``'s kinematics.

        ConfigurationError naming the key for a damaged table, a table of another arm or
        an inertia that is not physical.
        """
        if not isinstance(table, dict):
            raise ConfigurationError(f"{path}: 'dynamics' must be a table, got {table!r:.80}")
        bodies = [str(template.names[j]) for j in range(1, template.njoints)]
        if table.get("bodies") != bodies:
            raise ConfigurationError(
                f"{path}: dynamics.bodies {table.get('bodies')!r:.80} do not match the "
                f"robot's joints {bodies}"
            )
        full = _floats(table, "full", path, 10 * len(bodies) + template.nv)
        names = table.get("parameters")
        if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
            raise ConfigurationError(f"{path}: dynamics.parameters must be a list of names")
        beta = _floats(table, "beta", path, len(names))
        beta_ls = _floats(table, "beta_ls", path, len(names))
        beta_std = _floats(table, "beta_std", path, len(names))
        for j in range(len(bodies)):
            _check_physical(full[10 * j : 10 * j + 10], bodies[j], path)
        if np.any(full[10 * len(bodies) :] < 0):
            raise ConfigurationError(f"{path}: dynamics.full has a negative armature")
        method = table.get("method", "identified")
        info = {
            "method": method if isinstance(method, str) else "identified",
            "heldout_torque_error_pct": _optional(table, "heldout_torque_error_pct", path),
            "condition_number": _optional(table, "condition_number", path),
        }
        return cls.create(template, full, tuple(names), beta, beta_ls, beta_std, **info)


def _floats(table: dict[str, Any], key: str, path: Path, size: int) -> np.ndarray:
    value = table.get(key)
    ok = isinstance(value, list) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in value
    )
    if not isinstance(value, list) or not ok or len(value) != size:
        raise ConfigurationError(
            f"{path}: dynamics.{key} must be a list of {size} numbers, got {value!r:.80}"
        )
    arr = np.array(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{path}: dynamics.{key} must be finite")
    return arr


def _optional(table: dict[str, Any], key: str, path: Path) -> float:
    value = table.get(key)
    if value is None:
        return math.nan
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ConfigurationError(f"{path}: dynamics.{key} must be a number or null")
    return float(value)


def _check_physical(pi: np.ndarray, body: str, path: Path) -> None:
    """A positive mass and a positive semi-definite pseudo-inertia, else ConfigurationError."""
    mass = float(pi[0])
    if not mass > 0:
        raise ConfigurationError(f"{path}: dynamics: body {body!r} has mass {mass}, not > 0")
    eig = np.linalg.eigvalsh(pin.PseudoInertia.FromDynamicParameters(pi).toMatrix())
    if eig.min() < _PHYSICAL_TOL * mass:
        raise ConfigurationError(
            f"{path}: dynamics: body {body!r} is not physical (pseudo-inertia eigenvalue "
            f"{eig.min():.3g})"
        )


def _number_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
