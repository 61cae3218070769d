"""Gravity from a slow sweep up and back through a posture: the two passes paired.

At constant speed the monitor holds the whole torque the arm needs: gravity, and a sliding
friction that changes sign with the velocity. Two passes along the same line in joint
space, one each way, paired at the same place along it, average to gravity; a held posture
would carry whatever a sticking joint's friction kept (docs/identification.md, "Gravity on
a sticking arm").
"""

from __future__ import annotations

import numpy as np

from ffn.ident.motion import Recording

__all__ = ["pair_passes"]


def pair_passes(
    up: Recording,
    back: Recording,
    windows: tuple[np.ndarray, np.ndarray],
    center: np.ndarray,
    monitor_scale: np.ndarray,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q [rad], torque [N·m]) pairs: each cruising sample of ``up`` with ``back`` there.

    ``windows`` masks each pass's samples at constant speed. A sample's place along the line
    is the mean of its joints' offsets from ``center``; ``back`` is interpolated to each
    place of ``up`` inside its own range, and positions and torques are averaged.
    """
    s_up = np.mean(up.q[windows[0]] - center, axis=1)
    s_back = np.mean(back.q[windows[1]] - center, axis=1)
    q_up, q_back = up.q[windows[0]], back.q[windows[1]]
    y_up = up.monitor[windows[0]] * monitor_scale
    y_back = back.monitor[windows[1]] * monitor_scale
    order = np.argsort(s_back)
    inside = (s_up >= s_back.min()) & (s_up <= s_back.max()) if s_back.size else s_up < 0
    at = s_up[inside]
    n = center.shape[0]
    q_other = np.column_stack([np.interp(at, s_back[order], q_back[order, j]) for j in range(n)])
    y_other = np.column_stack([np.interp(at, s_back[order], y_back[order, j]) for j in range(n)])
    q_mean = 0.5 * (q_up[inside] + q_other)
    y_mean = 0.5 * (y_up[inside] + y_other)
    return list(zip(q_mean, y_mean, strict=True))
