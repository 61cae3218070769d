"""The only door between a forcefree law and an arm: read the state and the monitor, write qd."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ffn.errors import ParameterError

__all__ = [
    "DEFAULT_MONITOR_SAMPLING",
    "MONITOR_SAMPLINGS",
    "RobotInterface",
    "check_monitor_sampling",
]

#: What one torque-monitor reading can hold: ``"mean"``, the servo torque averaged over the
#: controller period (what a drive applied since the last read), or ``"last"``, the torque
#: of the period's last servo step. A law that predicts the servo must know which.
MONITOR_SAMPLINGS = ("mean", "last")
#: The simulated arm's reading (docs/theory.md, "Simulation choices").
DEFAULT_MONITOR_SAMPLING = "mean"


def check_monitor_sampling(value: str) -> str:
    """``value`` if it names a monitor sampling, else ParameterError naming the known ones."""
    if value not in MONITOR_SAMPLINGS:
        raise ParameterError(
            f"unknown monitor_sampling {value!r}; known: {', '.join(MONITOR_SAMPLINGS)}"
        )
    return value


@runtime_checkable
class RobotInterface(Protocol):
    """What an industrial controller offers to an add-on law, and nothing more.

    A simulated arm implements it (:class:`ffn.sim.SimulatedArm`); an adapter to a real
    controller could too.
    """

    @property
    def period_s(self) -> float:
        """The controller period: how often the reference may be written [s]."""
        ...

    def read_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions q [rad] and velocities dq [rad/s]."""
        ...

    def read_torque_monitor(self) -> np.ndarray:
        """The servo's torque monitor, in the monitor's own unit."""
        ...

    def write_reference(self, qd: np.ndarray) -> None:
        """The position reference qd [rad] for the next period."""
        ...

    def wait(self) -> None:
        """Block until the next controller period (a simulation advances to it)."""
        ...
