"""Fidelity measures of a realised motion against the ideal eq. (6) motion."""

from __future__ import annotations

import numpy as np

from ffn.sim.loop import Trajectory

__all__ = ["max_tip_error_mm", "nrmse", "peak_tip_displacement_mm"]


def _common(real: Trajectory, ideal: Trajectory) -> int:
    return min(real.t.shape[0], ideal.t.shape[0])


def nrmse(real: Trajectory, ideal: Trajectory) -> float:
    """Worst joint's RMS(q_real - q_ideal) / RMS(q_ideal - q0), over their common time.

    A run that tripped is compared over the time it lasted. Joints the ideal motion does not
    move (RMS below 1e-9 rad) are left out; if none moves, the result is the absolute RMS.
    """
    k = _common(real, ideal)
    err = np.sqrt(np.mean((real.q[:k] - ideal.q[:k]) ** 2, axis=0))
    ref = np.sqrt(np.mean((ideal.q[:k] - ideal.q[0]) ** 2, axis=0))
    moving = ref > 1e-9
    if not moving.any():
        return float(err.max())
    return float(np.max(err[moving] / ref[moving]))


def max_tip_error_mm(real: Trajectory, ideal: Trajectory) -> float:
    """Worst distance between realised and ideal tip positions [mm]."""
    k = _common(real, ideal)
    return float(1e3 * np.linalg.norm(real.tip[:k] - ideal.tip[:k], axis=1).max())


def peak_tip_displacement_mm(traj: Trajectory) -> float:
    """Largest distance of the tip from where it started [mm]."""
    return float(1e3 * np.linalg.norm(traj.tip - traj.tip[0], axis=1).max())
