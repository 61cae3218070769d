"""ffn: sensorless forcefree control for position-controlled industrial arms."""

from ffn.errors import ConfigurationError, FfnError, ParameterError, RobotNotFoundError
from ffn.robot import Robot, load_robot, registry_names

__version__ = "0.1.0"

__all__ = [
    "ConfigurationError",
    "FfnError",
    "ParameterError",
    "Robot",
    "RobotNotFoundError",
    "__version__",
    "load_robot",
    "registry_names",
]
