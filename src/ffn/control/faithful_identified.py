"""The faithful law with H and h of the arm's identified inertial parameters.

Model-based from identification: the momentum balance of the external-torque estimate uses
H(q) qdd + h(q, dq) of a Pinocchio model whose inertias and armature are those that the
dynamic identification found on the arm itself, through :class:`ffn.RobotInterface`
(:func:`ffn.ident.identify_dynamics`, docs/dynamics.md), never the URDF's. Like
``law="faithful-model"`` the gain 1/cf - 1 is not bounded, so cf < 1 follows eq. (6)
(docs/faithful.md) as well as the identified H is right.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ffn.control.faithful import FaithfulLaw
from ffn.control.law import Needs
from ffn.errors import ConfigurationError
from ffn.models.servo import ServoGains
from ffn.records import ArmModel, Estimates
from ffn.timing import Timing

__all__ = ["FaithfulIdentifiedLaw"]


class FaithfulIdentifiedLaw(FaithfulLaw):
    """:class:`~ffn.control.faithful.FaithfulLaw` with H and h from identified dynamics.

    Args:
        servo, estimates, cf, cd, cg, timing: as :class:`~ffn.control.faithful.FaithfulLaw`.
        dynamics: the identified dynamics
            (:class:`~ffn.ident.dynamics_params.IdentifiedDynamics`, or anything with a
            Pinocchio ``model`` of the identified inertias).
        **tuning: :class:`~ffn.control.faithful.FaithfulLaw`'s other arguments (delays and
            tuning constants).

    """

    name = "faithful-identified"
    description = (
        "the faithful law with the external torque estimated through H(q) and h(q, dq) of "
        "the arm's identified inertial parameters (model-based from identification)"
    )
    needs: ClassVar[Needs] = "identified"
    #: No force filter by default: this estimate of (F1) uses the arm's H and h, and the
    #: filter's lag would cost its cf < 1 fidelity on a rigid arm (not measured on elastic
    #: gears; ffn.control.shaping).
    force_filter_default: ClassVar[float] = 0.0

    def __init__(
        self,
        servo: ServoGains,
        estimates: Estimates,
        *,
        cf: float,
        cd: float,
        cg: float,
        timing: Timing | None = None,
        dynamics: Any = None,
        **tuning: Any,
    ) -> None:
        model = getattr(dynamics, "model", None)
        if not isinstance(model, pin.Model):
            raise ConfigurationError(
                f"law {self.name!r} needs dynamics= (identified dynamics: "
                "ffn.ident.identify_dynamics(...).dynamics(), `ffn identify ROBOT --dynamics "
                f"--out FILE`), got {dynamics!r:.80}"
            )
        if model.nv != servo.n:
            raise ConfigurationError(
                f"the identified dynamics have {model.nv} joints, the servo has {servo.n}"
            )
        self.dynamics = dynamics
        self._identified = model
        super().__init__(servo, estimates, cf=cf, cd=cd, cg=cg, timing=timing, **tuning)

    def _inertia_model(self) -> pin.Model:
        return self._identified

    @classmethod
    def from_arm_model(
        cls, model: ArmModel, *, cf: float, cd: float, cg: float, **tuning: Any
    ) -> FaithfulLaw:
        """The law on an identified arm model, which must carry identified dynamics."""
        if model.dynamics is None:
            raise ConfigurationError(
                f"law {cls.name!r} needs an arm model with identified dynamics (identify "
                "them: ffn.ident.identify_dynamics, or `ffn identify ROBOT --dynamics`)"
            )
        return super().from_arm_model(model, cf=cf, cd=cd, cg=cg, dynamics=model.dynamics, **tuning)

    def inertial_torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """H(q) qdd + h(q, dq) of the identified arm, without gravity [N·m]."""
        assert self._model0 is not None and self._data0 is not None
        return np.array(pin.rnea(self._model0, self._data0, q, dq, ddq))
