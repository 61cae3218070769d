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

__all__ = ["onto", "pair_passes"]


def onto(at: np.ndarray, places: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (rows per place) interpolated at each of ``at`` inside the places' range.

    Returns the mask of ``at`` inside that range and the interpolated rows there (linear,
    ``np.interp`` per column). How two passes over the same stretch are paired.
    """
    if places.size == 0:
        return np.zeros(at.shape, dtype=bool), values[:0]
    order = np.argsort(places)
    inside = (at >= places.min()) & (at <= places.max())
    x, rows = places[order], values[order]
    cols = [np.interp(at[inside], x, rows[:, j]) for j in range(rows.shape[1])]
    return inside, np.column_stack(cols) if cols else rows[:0]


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
    place of ``up`` inside its own range (:func:`onto`), and positions and torques averaged.
    """
    q_up, q_back = up.q[windows[0]], back.q[windows[1]]
    y_up = up.monitor[windows[0]] * monitor_scale
    y_back = back.monitor[windows[1]] * monitor_scale
    s_up, s_back = np.mean(q_up - center, axis=1), np.mean(q_back - center, axis=1)
    n = center.shape[0]
    inside, other = onto(s_up, s_back, np.hstack([q_back, y_back]))
    q_mean = 0.5 * (q_up[inside] + other[:, :n])
    y_mean = 0.5 * (y_up[inside] + other[:, n:])
    return list(zip(q_mean, y_mean, strict=True))
