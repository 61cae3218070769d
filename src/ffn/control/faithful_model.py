"""The faithful law with a robot model's inertia in its external-torque estimate.

Model-based, for comparison: the momentum balance uses Pinocchio's H(q) qdd + h(q, dq) of
the given model instead of the servo's nominal inertia, and the gain 1/cf - 1 is not bounded
(docs/faithful.md).
"""

from __future__ import annotations

from typing import ClassVar

import pinocchio as pin

from ffn.control.faithful import BIAS_GAIN, MONITOR_TIME_CONSTANT_S, FaithfulLaw
from ffn.control.law import Needs
from ffn.errors import ConfigurationError
from ffn.models.servo import ServoGains
from ffn.records import Estimates
from ffn.timing import Timing

__all__ = ["FaithfulModelLaw"]


class FaithfulModelLaw(FaithfulLaw):
    """:class:`~ffn.control.faithful.FaithfulLaw` with H and h from ``model``.

    Args:
        servo, estimates, cf, cd, cg, timing, bias_gain, monitor_time_constant_s: as
            :class:`~ffn.control.faithful.FaithfulLaw`.
        model: the Pinocchio model whose H(q) and h(q, dq) estimate the inertial torque.

    """

    name = "faithful-model"
    description = (
        "the faithful law with the external torque estimated through Pinocchio's H(q) and "
        "h(q, dq) of the robot model (model-based, for comparison)"
    )
    needs: ClassVar[Needs] = "model"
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
        model: pin.Model | None = None,
        bias_gain: float = BIAS_GAIN,
        monitor_time_constant_s: float = MONITOR_TIME_CONSTANT_S,
        average_start: bool = False,
    ) -> None:
        if model is None:
            raise ConfigurationError(f"law {self.name!r} needs model= (a Pinocchio model)")
        self._given_model = model
        super().__init__(
            servo,
            estimates,
            cf=cf,
            cd=cd,
            cg=cg,
            timing=timing,
            bias_gain=bias_gain,
            monitor_time_constant_s=monitor_time_constant_s,
            average_start=average_start,
        )

    def _inertia_model(self) -> pin.Model:
        return self._given_model
