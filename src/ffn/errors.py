"""The errors ffn raises: one root, a few precise subclasses."""

from __future__ import annotations

__all__ = ["ConfigurationError", "FfnError", "ParameterError", "RobotNotFoundError"]


class FfnError(Exception):
    """Root of every error raised by ffn."""


class ParameterError(FfnError, ValueError):
    """A value is outside what is allowed (sign, finiteness, shape, a known name)."""


class RobotNotFoundError(FfnError, LookupError):
    """A robot spec names no registry entry, example-robot-data robot or URDF file."""


class ConfigurationError(FfnError):
    """A robot file or a combination of options is inconsistent."""
