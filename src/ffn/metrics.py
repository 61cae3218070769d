"""Fidelity measures of a realised motion against the ideal eq. (6) motion."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ffn.records import Trajectory
from ffn.robot import Robot

__all__ = [
    "STILL_JOINT_FRACTION",
    "joint_nrmse",
    "loaded_nrmse",
    "max_tip_error_mm",
    "nrmse",
    "peak_push_torque",
    "peak_tip_displacement_mm",
]

#: A joint whose ideal RMS travel is below this fraction of the largest joint's is left out
#: of the worst-joint nrmse. Chosen: such a joint barely moves in eq. (6), and dividing by
#: its tiny travel measures the denominator, not the fidelity; the tip error still sees it.
STILL_JOINT_FRACTION = 0.01


def _common(real: Trajectory, ideal: Trajectory) -> int:
    return min(real.t.shape[0], ideal.t.shape[0])


def _rms(real: Trajectory, ideal: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, RMS(q_real - q_ideal) and RMS(q_ideal - q0) over the common samples."""
    k = _common(real, ideal)
    err = np.sqrt(np.mean((real.q[:k] - ideal.q[:k]) ** 2, axis=0))
    ref = np.sqrt(np.mean((ideal.q[:k] - ideal.q[0]) ** 2, axis=0))
    return err, ref


def nrmse(real: Trajectory, ideal: Trajectory) -> float:
    """Worst joint's RMS(q_real - q_ideal) / RMS(q_ideal - q0) over the run.

    A run that tripped did not follow eq. (6): its nrmse is infinite. Joints that eq. (6)
    barely moves (:data:`STILL_JOINT_FRACTION`) are left out; if none moves, the result is
    the absolute RMS error [rad].
    """
    if not real.stable:
        return math.inf
    err, ref = _rms(real, ideal)
    if ref.max() <= 1e-12:
        return float(err.max())
    return float(np.nanmax(_relative(err, ref, real.stable)))


def joint_nrmse(real: Trajectory, ideal: Trajectory) -> np.ndarray:
    """Each joint's RMS(q_real - q_ideal) / RMS(q_ideal - q0); NaN for a still joint.

    Still: below :data:`STILL_JOINT_FRACTION` of the largest joint's travel, or every joint
    when eq. (6) does not move at all. :func:`nrmse` is the largest of these. A run that
    tripped gives infinity on the moving joints.
    """
    return _relative(*_rms(real, ideal), real.stable)


def _relative(err: np.ndarray, ref: np.ndarray, stable: bool) -> np.ndarray:
    """The ratio err / ref on the moving joints (infinite if not ``stable``), NaN elsewhere."""
    out = np.full(err.shape, np.nan)
    if ref.max() <= 1e-12:
        return out
    moving = ref >= STILL_JOINT_FRACTION * ref.max()
    out[moving] = err[moving] / ref[moving] if stable else np.inf
    return out


def peak_push_torque(robot: Robot, traj: Trajectory, frame: str | None = None) -> np.ndarray:
    """Largest ``abs(J(q)^T f)`` per joint over ``traj`` [N·m]: its force's torque on each joint.

    ``traj.force`` acting at the origin of ``frame`` (the robot's tip frame if None), through
    that frame's world-aligned linear Jacobian, as the simulator applies it.
    """
    model = robot.model
    data = model.createData()
    fid = robot.tip_frame_id if frame is None else robot.frame_id(frame)
    peak = np.zeros(robot.nq)
    for q, f in zip(traj.q, traj.force, strict=True):
        if not f.any():
            continue
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        tau = np.reshape(jac, (6, robot.nq))[:3].T @ f
        np.maximum(peak, np.abs(tau), out=peak)
    return peak


def loaded_nrmse(
    robot: Robot, real: Trajectory, ideal: Trajectory, frame: str | None = None
) -> tuple[float | None, np.ndarray]:
    """The nrmse over the joints the force loads, and which joints those are (a mask).

    Loaded: moving in eq. (6) (:func:`joint_nrmse`) and pushed, at some time, by at least
    the robot file's Coulomb friction (:func:`peak_push_torque`). A joint the force loads
    less moves in eq. (6) by the other joints' coupling, or the friction that (1 - cd)
    removes; on an arm, its own friction holds it and its motor's torque, which is all a
    sensorless law reads, does not see the push (docs/robustness.md). None: no such joint.
    """
    per = joint_nrmse(real, ideal)
    loaded = ~np.isnan(per) & (peak_push_torque(robot, ideal, frame) >= robot.friction.coulomb)
    return (float(per[loaded].max()) if loaded.any() else None), loaded


def max_tip_error_mm(real: Trajectory, ideal: Trajectory) -> float:
    """Worst distance between realised and ideal tip positions [mm]; infinite if tripped."""
    if not real.stable:
        return math.inf
    k = _common(real, ideal)
    return float(1e3 * np.linalg.norm(real.tip[:k] - ideal.tip[:k], axis=1).max())


def peak_tip_displacement_mm(traj: Trajectory) -> float:
    """Largest distance of the tip from where it started [mm], over the time it ran."""
    return float(1e3 * np.linalg.norm(traj.tip - traj.tip[0], axis=1).max())
