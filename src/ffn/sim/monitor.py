"""The servo's torque monitor: joint torque in the monitor's unit, sampled, optionally noisy."""

from __future__ import annotations

import numpy as np

from ffn._validate import scalar

__all__ = ["TorqueMonitor"]


class TorqueMonitor:
    """Reports the servo torque divided by the monitor scale, plus optional Gaussian noise.

    Args:
        scale: joint torque per monitor unit, per joint [N·m/unit].
        noise_sigma: standard deviation of additive noise [monitor unit].
        filter_time_constant_s: first-order low-pass on the reading [s]; 0 is none.
        period_s: sampling period of the reading (the controller's) [s].
        seed: seed of the noise generator.

    """

    def __init__(
        self,
        scale: np.ndarray,
        noise_sigma: float = 0.0,
        filter_time_constant_s: float = 0.0,
        period_s: float = 1e-3,
        seed: int = 0,
    ) -> None:
        self.scale = np.asarray(scale, dtype=float)
        self.noise_sigma = scalar("noise_sigma", noise_sigma, nonnegative=True)
        tf = scalar("filter_time_constant_s", filter_time_constant_s, nonnegative=True)
        self._alpha = 1.0 if tf == 0 else 1.0 - float(np.exp(-period_s / tf))
        self._rng = np.random.default_rng(seed)
        self._state: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the filter state (the next reading starts it afresh)."""
        self._state = None

    def sample(self, tau_servo: np.ndarray) -> np.ndarray:
        """A reading [monitor unit] of the servo torque ``tau_servo`` [N·m]."""
        reading = tau_servo / self.scale
        if self._state is None or self._alpha == 1.0:
            self._state = reading
        else:
            self._state = self._state + self._alpha * (reading - self._state)
        if self.noise_sigma > 0:
            return self._state + self._rng.normal(0.0, self.noise_sigma, reading.shape)
        return self._state
