"""Simulation truth: plant, servos, monitor, forces, the ideal eq. (6) twin and the loop."""

from ffn.sim.forces import Push
from ffn.sim.ideal import IdealArm
from ffn.sim.loop import (
    DEFAULT_CONTROLLER_PERIOD_S,
    DEFAULT_SERVO_PERIOD_S,
    SimulatedArm,
    Trajectory,
    run_forcefree,
    run_ideal,
)
from ffn.sim.monitor import TorqueMonitor
from ffn.sim.plant import Plant
from ffn.sim.servo import SERVOS, IdealServo, PPIServo
from ffn.sim.truth import Estimates, dynamic_parameters, true_estimates

__all__ = [
    "DEFAULT_CONTROLLER_PERIOD_S",
    "DEFAULT_SERVO_PERIOD_S",
    "SERVOS",
    "Estimates",
    "IdealArm",
    "IdealServo",
    "PPIServo",
    "Plant",
    "Push",
    "SimulatedArm",
    "TorqueMonitor",
    "Trajectory",
    "dynamic_parameters",
    "run_forcefree",
    "run_ideal",
    "true_estimates",
]
