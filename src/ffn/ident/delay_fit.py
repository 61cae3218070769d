"""The reference's transport delay, to a servo sample, from the positions' step responses.

An interface delivers a reference some time after the law wrote it, and the servo uses it
from its next sample: a delay of whole controller periods and a part of one (quarter
periods at the default timing, docs/truth.md). Commissioning's torque regression
(ffn.ident.servo_fit) tells the whole periods apart, but not the part: a reference that
arrives late in a period and a reading that lags its period (a current loop, a monitor
delay) both spread a step's torque over two readings, and the regression cannot say which
of the two it is (measured: on an arm with a 0.17 ms current lag, a half-period delay is
taken for none and a mix of 0.65).

The positions tell them apart: the encoder reads the joint at the period's end with no
monitor in between, and the joint starts to move when the servo starts to use the step.
So each reference step of the commissioning excitation is cut out of the recording (the
motion it would have made without the step extrapolated by a quadratic through the three
positions before it), and its response over :data:`WINDOW_PERIODS` periods is compared with
the local model's response to a step arriving at each servo sample, its size fitted. The
model has the law's structure (ffn.control.servo_model: the P-PI servo of Fig. 1 on an
inertia, with the drive's velocity filter) and two things the law's does not: per joint,
the inertia scale of :data:`INERTIA_SCALES` that fits best (a joint's inertia is not its
nominal Ktau away from home or with coupled links; measured: with Ktau alone the KR 6's
rigid arm reads one servo sample early at every delay), and the current-loop lag of
:data:`LAGS_S` that fits best (a lag delays the torque, and so the response, by about its
time constant: without it the delay found is the reference's plus the lag). Beyond the
largest lag tried, the rest of a lag still reads as delay: one sample long on random draws
with a 0.19-0.30 ms lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ffn.ident.motion import Recording
from ffn.models.servo import ServoGains
from ffn.timing import Timing

__all__ = [
    "INERTIA_SCALES",
    "LAGS_S",
    "RESOLVED_RATIO",
    "WINDOW_PERIODS",
    "DelayFit",
    "fit_reference_delay",
    "step_responses",
]

#: Controller periods of each step's response compared [periods]. Chosen: 4, longer than
#: the largest delay the fit looks for (3 periods, ffn.ident.servo_fit's
#: MAX_REFERENCE_DELAY) and short beside the shortest hold of a step (40 ms). Picked from 2,
#: 3, 4 and 6 on 32 arms (MK3S and KR 6: an interface delay of 0, 1 and 2 periods around
#: the simulated arm, 12 random truth draws, ``typical``): 4 finds the delay to the sample
#: on 27, and is one sample long on the other 5, draws with a 0.19-0.30 ms current lag; 6
#: on 16 (errors of -1 and +1), 3 on 24, 2 on 20 (up to 7 samples short).
WINDOW_PERIODS = 4
#: The joint inertias tried, over the servo's nominal Ktau. Chosen: a factor sqrt(2) apart
#: from 1/4 to 4, the span of the registry arms' H(q) diagonal over their nominal inertias.
INERTIA_SCALES = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
#: The current-loop lags tried [s]. Chosen: 0-0.3 ms, the range of docs/truth.md (drive
#: current loops of 2-10 kHz bandwidth), so that a lag is not taken for delay. Measured
#: against lag 0 alone (the delay found is then the reference's plus the lag): on 100 random
#: draws of the tip push, 291 of 300 MK3S runs and 292 of 300 KR 6 runs stable, against 295
#: and 293 with the lags (docs/robustness.md, "A reference part of the way into a period").
#: Not beyond 0.3 ms: with candidates to 0.5 ms the ``harsh`` KR 6 (0.3 ms) is found to the
#: sample, but on the law's own simulator a delay of 0.25 or 2.25 periods is then taken for
#: a lag, one sample short (tests/test_reference_part.py).
LAGS_S = (0.0, 0.1e-3, 0.2e-3, 0.3e-3)
#: How much better than its neighbours (one servo sample either side) the best delay must
#: fit to count as resolved. Chosen: 2 (half their residual). On the rigid MK3S the best
#: fits 25 times better (``typical``); on elastic gears the rigid local model fits every
#: candidate about as badly (the UR10's 1.2 times on ``typical``, one sample short), and
#: commissioning then keeps the torque fit's whole periods (ffn.ident.commission).
RESOLVED_RATIO = 2.0


@dataclass(frozen=True)
class DelayFit:
    """The delay found and how well each candidate fitted.

    Attributes:
        samples: the delay [servo samples] (``periods * substeps + part``).
        periods: its whole controller periods.
        part: the servo samples beyond them.
        cost: per candidate delay 0..largest, the responses' residual over their size,
            summed over the steps and joints (each joint at its best inertia scale).
        steps: how many steps were compared.
        resolved: the best fits :data:`RESOLVED_RATIO` times better than both neighbours.

    """

    samples: int
    periods: int
    part: int
    cost: np.ndarray
    steps: int
    resolved: bool


def step_responses(
    servo: ServoGains,
    timing: Timing,
    velocity_filter_s: float,
    largest: int,
    scale: float,
    lag_s: float = 0.0,
) -> np.ndarray:
    """Position response of the local model to a unit reference step, per arrival sample.

    The step is written at t = 0 and used from servo sample D on, D = 0..``largest``; the
    joint's inertia is ``scale`` times the servo's nominal Ktau. Returns shape
    (largest + 1, WINDOW_PERIODS, n): the position at each of the next periods' ends.
    """
    n, steps, dt = servo.n, timing.substeps, timing.servo_period_s
    k = servo.ktau * servo.kv
    a = 1.0 - math.exp(-dt / velocity_filter_s) if velocity_filter_s > 0 else 1.0
    delays = np.arange(largest + 1)[:, None]
    b = 1.0 - math.exp(-dt / lag_s) if lag_s > 0 else 1.0  # the current loop's lag
    q, v, f, z, torque = (np.zeros((largest + 1, n)) for _ in range(5))
    out = np.zeros((largest + 1, WINDOW_PERIODS, n))
    for p in range(WINDOW_PERIODS):
        for j in range(steps):
            ref = (p * steps + j >= delays).astype(float)
            e_v = servo.kp * (ref - q) - f
            torque = torque + b * (k * (e_v + z) - torque)
            z = z + (dt / servo.ti) * e_v
            v = v + (dt / (scale * servo.ktau)) * torque
            q = q + dt * v
            f = f + a * (v - f)
        out[:, p] = q
    return out


def fit_reference_delay(
    rec: Recording, servo: ServoGains, timing: Timing, velocity_filter_s: float, largest: int
) -> DelayFit:
    """The delay [servo samples, 0..``largest``] whose step responses fit ``rec`` best.

    ``rec``: the commissioning excitation (row k: the reference written before period k and
    the position at its end); ``servo``: the documented gains.
    """
    templates = [
        step_responses(servo, timing, velocity_filter_s, largest, s, lag)
        for s in INERTIA_SCALES
        for lag in LAGS_S
    ]
    qd, q = rec.qd, rec.q
    rows, n = q.shape
    total = np.zeros(largest + 1)
    count = 0
    before = np.arange(-2, 1)  # the three ends before a step, in periods
    after = np.arange(1, WINDOW_PERIODS + 1)
    for joint in range(n):
        cost = np.zeros((len(templates), largest + 1))
        for k in range(3, rows - WINDOW_PERIODS + 1):
            size = qd[k, joint] - qd[k - 1, joint]
            if size == 0.0:
                continue
            coef = np.polyfit(before, q[k - 3 : k, joint], 2)
            response = (q[k : k + WINDOW_PERIODS, joint] - np.polyval(coef, after)) / size
            norm = float(response @ response) or 1.0
            for i, tpl in enumerate(templates):
                g = tpl[:, :, joint]
                gain = (g @ response) / np.maximum(np.einsum("dw,dw->d", g, g), 1e-300)
                r = response[None, :] - gain[:, None] * g
                cost[i] += np.einsum("dw,dw->d", r, r) / norm
            count += 1
        total += cost[int(np.argmin(cost.min(axis=1)))]
    best = int(np.argmin(total))
    near = [total[d] for d in (best - 1, best + 1) if 0 <= d <= largest]
    resolved = bool(count) and all(RESOLVED_RATIO * total[best] <= c for c in near)
    return DelayFit(best, best // timing.substeps, best % timing.substeps, total, count, resolved)
