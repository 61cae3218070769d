"""The model-free law's force gain on an arm whose inertia was identified.

The model-free law estimates the external torque with the servo's nominal inertia Ktau in
place of the arm's H (ffn.control.faithful, docs/faithful.md). Fed back with the gain
k = 1/cf - 1, that leaves the arm an apparent inertia of H - (1 - cf_r) Ktau, cf_r =
1 / (1 + k): along an eigenvector of Ktau H^-1 with eigenvalue lambda, a fraction
1 - (1 - cf_r) lambda of H, against the cf_r asked for. Where Ktau overestimates H
(lambda > 1) the arm is lighter than asked, and past lambda = 1 / (1 - cf_r) its inertia
is negative: it runs away. The KR 6's coupled A2 / A3 pair has lambda 1.93 at home and up to
2.37 within 0.5 rad of it: at the default bound k = 0.9 (cf_r = 0.526) that direction keeps
0.085 of H at home, a sixth of what cf_r asks for, and none at lambda = 2.11.

A model-free law cannot know lambda. Where the arm's inertia has been identified from the arm
itself (:func:`ffn.ident.identify_dynamics`), :func:`identified_bound` bounds k so that
the direction Ktau overestimates most keeps at least :data:`INERTIA_FLOOR` of the inertia
cf_r gives where Ktau is right, over the postures within :data:`POSTURE_SPAN_RAD` of the
identification's home:

    1 - (1 - cf_r) lambda >= floor cf_r    <=>    k <= (1 - floor) / (lambda - 1).

The law's estimate stays Ktau's (the law stays model-free in what it feeds back); the
identified H only sets how far it may go, and the law says so (its ``bound_note``, in the
cf_realised warning).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ffn._validate import scalar
from ffn.errors import ConfigurationError
from ffn.records import ArmModel

__all__ = [
    "INERTIA_FLOOR",
    "POSTURE_SAMPLES",
    "POSTURE_SPAN_RAD",
    "force_gain_for_ratio",
    "identified_bound",
    "largest_inertia_ratio",
]

#: The least share of cf_r's inertia the direction Ktau overestimates most keeps. Chosen:
#: one half, so that no direction is more than twice as light as asked (the only value
#: tried); on random KR 6 draws 0-11 the bound from the identified H takes the tip push at
#: cf = 0.5 from nrmse 0.91-7.7 (the constant bound) to 0.37-0.51 (docs/faithful.md, "A
#: bound from the identified inertia").
INERTIA_FLOOR = 0.5
#: Half-width [rad] of the box of postures around home over which the largest ratio is
#: taken. Chosen: 0.5 rad, the reach of the suite's pushes (their joints travel up to about
#: 0.6 rad) and the range docs/faithful.md's lambda table uses.
POSTURE_SPAN_RAD = 0.5
#: Postures sampled in that box (home first). Chosen: 200, the number on which the dynamic
#: identification checks H positive definite (ffn.ident.dynamics.DynamicsConfig).
POSTURE_SAMPLES = 200


def largest_inertia_ratio(
    model: pin.Model,
    ktau: npt.ArrayLike,
    home: npt.ArrayLike,
    *,
    span_rad: float = POSTURE_SPAN_RAD,
    samples: int = POSTURE_SAMPLES,
    seed: int = 0,
) -> float:
    """The largest eigenvalue of Ktau H(q)^-1 over postures within ``span_rad`` of ``home``.

    ``model``'s H includes its armature; postures are clipped to its position limits. The
    eigenvalues are those of the symmetric Ktau^1/2 H^-1 Ktau^1/2 (the same, and real).
    """
    span_rad = scalar("span_rad", span_rad, nonnegative=True)
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise ConfigurationError(f"samples must be a whole number >= 1, got {samples!r}")
    k = np.asarray(ktau, dtype=float)
    q0 = np.asarray(home, dtype=float)
    if k.shape != (model.nv,) or q0.shape != (model.nq,):
        raise ConfigurationError(
            f"Ktau needs {model.nv} values and home {model.nq}, got shapes {k.shape}, {q0.shape}"
        )
    data = model.createData()
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    offsets = np.random.default_rng(seed).uniform(-span_rad, span_rad, (samples, model.nv))
    offsets[0] = 0.0
    root = np.sqrt(k)
    largest = 0.0
    for offset in offsets:  # a joint of unbounded range (cos, sin) is not clipped
        q = np.clip(pin.integrate(model, q0, offset), lower, upper)
        h = pin.crba(model, data, q)
        h = np.triu(h) + np.triu(h, 1).T
        inv = np.linalg.inv(h)
        largest = max(largest, float(np.linalg.eigvalsh(root[:, None] * inv * root).max()))
    return largest


def force_gain_for_ratio(ratio: float, ceiling: float, floor: float = INERTIA_FLOOR) -> float:
    """The largest gain k <= ``ceiling`` that keeps ``floor`` of cf_r's inertia at ``ratio``."""
    ratio = scalar("ratio", ratio, positive=True)
    if not 0.0 <= floor < 1.0:
        raise ConfigurationError(f"floor must lie in [0, 1), got {floor!r}")
    if ratio <= 1.0:
        return ceiling
    return min(ceiling, (1.0 - floor) / (ratio - 1.0))


def identified_bound(model: ArmModel, cf: float, ceiling: float) -> dict[str, Any]:
    """A model-free law's ``max_force_gain`` and ``bound_note`` on ``model``, where it has any.

    Empty unless the arm model carries identified dynamics
    (:class:`~ffn.ident.dynamics_params.IdentifiedDynamics`, with the ``home`` its motions
    were centred on) and cf < 1 (a gain to bound).
    """
    dynamics = model.dynamics
    if dynamics is None or 1.0 / scalar("cf", cf, positive=True) - 1.0 <= 0.0:
        return {}
    home = getattr(dynamics, "home", None)
    inertias = getattr(dynamics, "model", None)
    if home is None or not isinstance(inertias, pin.Model):
        raise ConfigurationError(
            f"a force-gain bound needs identified dynamics with a model and a home, got "
            f"{dynamics!r:.80}"
        )
    ratio = largest_inertia_ratio(inertias, model.servo.ktau, home)
    gain = force_gain_for_ratio(ratio, ceiling)
    seen = f"largest lambda(Ktau H^-1) {ratio:.3g} within {POSTURE_SPAN_RAD:g} rad of home"
    if gain < ceiling:
        note = f"identified inertia: {seen}, keeping {INERTIA_FLOOR:g} of cf_realised's inertia"
    else:  # the identified inertia allows more than the constant: the constant acts
        note = f"the constant bound {ceiling:g}; the identified inertia allows more ({seen})"
    return {"max_force_gain": gain, "bound_note": note}
