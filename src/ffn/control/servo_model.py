"""The faithful law's local model of the servo, and the layout of its state.

The model of each joint: inertia Ktau (the servo's nominal inertia), a constant rest torque
r besides the servo's (Ktau qdd = tau_s + r), the servo of Fig. 1 sampled every servo period
with the reference held, its velocity the backward difference of its position samples. Over
one controller period everything is linear in the initial following error, velocity,
integral state and r (:func:`period_means`, :func:`period_ends`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ffn._validate import scalar
from ffn.models.servo import ServoGains
from ffn.timing import Timing

__all__ = [
    "MAX_DELAY_PERIODS",
    "OUTPUTS",
    "REST_TIME_CONSTANT_LONG_S",
    "REST_TIME_CONSTANT_S",
    "STATE",
    "StateLayout",
    "dot3",
    "held_references",
    "hermite_means",
    "linear_part",
    "missed_torque",
    "period_ends",
    "period_means",
    "predict",
    "probe_linear",
    "reanchor",
    "rest_ahead",
    "rest_time_constant",
    "segment",
    "split_period",
]


def segment(
    servo: ServoGains, timing: Timing, samples: int | None = None, switch: int | None = None
) -> dict[str, np.ndarray]:
    """Coefficients of the local model over ``samples`` servo samples, per joint.

    The local model of each joint: inertia Ktau (the servo's nominal inertia), a constant
    rest torque r besides the servo's (Ktau qdd = tau_s + r), the servo of Fig. 1 sampled
    every servo period, its velocity the backward difference of its position samples. The
    reference is held, or (``switch``) steps by delta at that sample: a reference that
    arrives part of the way through a controller period (a transport delay of a fraction of
    a period). Every quantity is then linear in the initial following error e0, velocity v0,
    integral state z0, r and delta:

        value = c[0] e0 + c[1] v0 + c[2] z0 + c[3] r + c[4] delta.

    Returns:
        The coefficients c, shape (5, n) each: the means over the samples of the servo
        torque ``"tau"``, following error ``"e"``, velocity ``"v"`` and integral state
        ``"z"``, and the states after them, ``"e_end"``, ``"v_end"``, ``"z_end"``.
        ``samples`` defaults to a controller period's.

    """
    steps = timing.substeps if samples is None else samples
    n = servo.n
    dt = timing.servo_period_s
    k = servo.ktau * servo.kv
    # coefficient rows over the basis (e0, v0, z0, r, delta)
    e, v, z, r = (np.zeros((5, n)) for _ in range(4))
    e[0], v[1], z[2], r[3] = 1.0, 1.0, 1.0, 1.0
    sums = [np.zeros((5, n)) for _ in range(4)]
    for j in range(steps):
        if j == switch:
            e[4] += 1.0
        e_v = servo.kp * e - v
        tau = k * (e_v + z)
        for total, value in zip(sums, (tau, e, v, z), strict=True):
            total += value
        z = z + (dt / servo.ti) * e_v
        v = v + (dt / servo.ktau) * (tau + r)
        e = e - dt * v
    out = {
        name: total / max(steps, 1) for name, total in zip("tau e v z".split(), sums, strict=True)
    }
    out.update(e_end=e, v_end=v, z_end=z)
    return out


def split_period(
    servo: ServoGains, timing: Timing, switch: int
) -> dict[str, dict[str, np.ndarray]]:
    """The local model where each reference arrives ``switch`` servo samples into a period.

    ``"last"``: a period whose reference steps by delta at that sample (the last period a
    law measures); ``"head"``: its first ``switch`` samples (:func:`segment` each).
    """
    return {"last": segment(servo, timing, switch=switch), "head": segment(servo, timing, switch)}


def period_means(
    servo: ServoGains, timing: Timing
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of the servo's means over one held controller period, per joint.

    :func:`segment` over a period with the reference held: the means of the servo torque,
    the following error, the velocity and the integral state, each linear in the initial
    following error e0, velocity v0, integral state z0 and r,

        mean = c[0] e0 + c[1] v0 + c[2] z0 + c[3] r.

    Returns:
        The coefficients c, shape (4, n) each, of the mean torque, following error,
        velocity and integral state.

    """
    c = segment(servo, timing)
    return c["tau"][:4], c["e"][:4], c["v"][:4], c["z"][:4]


def period_ends(servo: ServoGains, timing: Timing) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of the local model's state at the end of one held period, per joint.

    The same local model as :func:`period_means`; the following error, velocity and integral
    state after the period's servo samples, each linear in (e0, v0, z0, r): shape (4, n).
    A law that writes references a few periods ahead of their use (an interface's
    transport delay) predicts with them.
    """
    c = segment(servo, timing)
    return c["e_end"][:4], c["v_end"][:4], c["z_end"][:4]


#: The state the step's linear map reads, in order, each one n-vector: q, dq now; the
#: reference sent, q and dq at the last step; the integral state then, the correction, the
#: last target; the monitor's reading now [N·m].
STATE = ("q", "dq", "qd_prev", "q_prev", "dq_prev", "z0", "bias", "target_prev", "tau_s")
#: Rows of FaithfulLaw.linear_part without delays.
OUTPUTS = 12
#: Time constant [s] of the low-pass on the rest torque r where the law predicts across one
#: period of reference delay. r = Ktau acc - M reads the acceleration with the servo's nominal
#: inertia Ktau; above an elastic gear's mode the servo moves the motor alone, a share s of
#: that inertia (0.12 on a UR10 shoulder), so r holds (1/s - 1) times the servo's own torque
#: change there, and predicting with it closes a loop of that gain: a disturbance observer
#: must low-pass its estimate where its model is wrong. Chosen from measurements (docs/
#: robustness.md, "The rest torque across a delay"): 2 ms stops the UR5, UR10 and TALOS arm
#: tripping on ``typical``; 1 ms does not on the UR10; 50 ms costs fidelity there (the UR10
#: (1, 0.5, 0) demo push 0.018 -> 0.028, the KR 6 (1, 0, 0) 0.086 -> 0.128).
REST_TIME_CONSTANT_S = 0.002
#: The same from two periods of reference delay on [s]. The loop closes over one more period,
#: so its phase turns twice as fast and a low-pass must cut its gain at a lower frequency.
#: Chosen from measurements (docs/robustness.md, "The rest torque across two periods"): the
#: UR10 on ``typical`` with two periods of delay trips at 2 and 8 ms, runs at 20 ms and more;
#: on ``harsh`` it needs 50 ms at (1, 0, 0); the KR 6's random draws 90 and 91 (a 1.67-period
#: delay, commissioned as 2) run at 50 ms.
REST_TIME_CONSTANT_LONG_S = 0.05


def rest_time_constant(reference_delay: int, value: float | None = None) -> float:
    """The rest filter's time constant [s]: ``value``, checked, or the delay's default.

    The default for ``reference_delay`` periods is :data:`REST_TIME_CONSTANT_S` up to one,
    :data:`REST_TIME_CONSTANT_LONG_S` from two on. ParameterError for a negative or
    non-finite ``value``.
    """
    if value is None:
        return REST_TIME_CONSTANT_S if reference_delay <= 1 else REST_TIME_CONSTANT_LONG_S
    return scalar("rest_time_constant_s", value, nonnegative=True)


#: Longest delay the law predicts over [controller periods]. Chosen: 8, four times the
#: two cycles that external-control interfaces add, far beyond any loop worth closing.
MAX_DELAY_PERIODS = 8


class StateLayout:
    """Where each n-vector sits in the law's state: :data:`STATE`, then the queues.

    With a reference delay d: the references sent for the next d periods, then their
    targets less the correction each carried (the oldest first; the slots qd_prev and
    target_prev of STATE hold the period just ended). A law whose delay has a part of a
    period beyond its whole periods queues one more: the oldest is held into the coming
    period. With a monitor delay m: the modelled
    readings of the m periods not yet reported, the oldest first. With ``rest`` (a
    reference delay and a rest filter): the low-passed rest torque the prediction uses,
    last. The rows after the targets (the ``tail``) are copied from the linear part's last
    rows at each step.
    """

    def __init__(self, d: int, m: int, rest: bool = False) -> None:
        self.d, self.m = d, m
        self.references = len(STATE)
        self.targets = self.references + d
        self.monitor_queue = self.targets + d
        self.rest = self.monitor_queue + m if rest else None
        self.tail = m + (1 if rest else 0)
        self.size = self.monitor_queue + self.tail

    def fill_queues(
        self, state: np.ndarray, n: int, q: np.ndarray, tau_s: np.ndarray, z0: np.ndarray
    ) -> None:
        """The queues of an arm at rest: references at q, targets the held torque.

        The filtered rest torque starts at -tau_s, the rest of an arm at rest (Ktau 0 - M).
        """
        if self.rest is not None:
            state[self.rest * n : (self.rest + 1) * n] = -tau_s
        for i in range(self.d):
            state[(self.references + i) * n : (self.references + i + 1) * n] = q
            state[(self.targets + i) * n : (self.targets + i + 1) * n] = tau_s
        for i in range(self.m):
            state[(self.monitor_queue + i) * n : (self.monitor_queue + i + 1) * n] = z0

    def shift(
        self,
        state: np.ndarray,
        n: int,
        qd: np.ndarray,
        target: np.ndarray,
        monitor_queue: np.ndarray,
    ) -> None:
        """Advance the queues by one period: the newest reference and target join.

        ``monitor_queue``: the linear part's tail rows (the readings, the filtered rest).
        """
        for start in (self.references, self.targets) if self.d else ():
            block = state[start * n : (start + self.d) * n]
            block[: (self.d - 1) * n] = block[n:].copy()
        if self.d:
            last_ref = (self.references + self.d - 1) * n
            state[last_ref : last_ref + n] = qd
            last_target = (self.targets + self.d - 1) * n
            state[last_target : last_target + n] = target
        if self.tail:
            start = self.monitor_queue * n
            state[start : start + self.tail * n] = np.asarray(monitor_queue).ravel()


def missed_torque(
    law: Any, mean: np.ndarray, target_prev: np.ndarray, bias: np.ndarray
) -> np.ndarray:
    """What the local model got wrong, less the correction it already carries [N·m].

    The servo delivered ``mean`` where the model meant target - bias_then. Without a delay
    ``target_prev`` is the target and bias_then is ``bias``; with one the queue holds each
    period's target less its correction (bias_then), so corrections made since, still on
    their way, are not counted twice. Either way it is the model's error c less ``bias``, and
    bias + gain (c - bias) moves towards c whatever the delay; correcting by the raw
    difference instead is a delayed integrator, unstable at a gain of 0.5 from two periods
    of delay on (docs/robustness.md, "The realisation error across a delay").
    """
    missed = mean - target_prev
    if law._layout.d:
        missed = missed - bias
    return missed


def rest_ahead(law: Any, rows: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The rest torque the prediction across a reference delay uses, and the row it keeps.

    Without a rest filter (``law._layout.rest`` None) that is ``rest`` itself; with one, the
    first-order low-pass of gain ``law._rest_gain`` per period, held in the state's last row.
    """
    slot = law._layout.rest
    if slot is None:
        return rest, []
    held = rows[slot]
    now = held + law._rest_gain * (rest - held)
    return now, [now]


def predict(
    law: Any, rows: np.ndarray, now: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The local model's (q, dq, z) after the references already sent but not yet used.

    ``now`` is (q, dq, z, rest) at the step (FaithfulLaw.linear_part without a velocity
    filter; ffn.control.filtered has its own).
    """
    q, dq, z, rest = now
    lay = law._layout
    e_end, v_end, z_end = law._ends
    first = 0
    if law._split is not None:  # the oldest queued reference, from the switch on
        reference, head = rows[lay.references], law._split["head"]
        x = (reference - q, dq, z)
        e_next = dot3(head["e_end"], x) + head["e_end"][3] * rest
        dq = dot3(head["v_end"], x) + head["v_end"][3] * rest
        z = dot3(head["z_end"], x) + head["z_end"][3] * rest
        q, first = reference - e_next, 1
    for i in range(first, lay.d):
        reference = rows[lay.references + i]
        x = (reference - q, dq, z)
        e_next = dot3(e_end, x) + e_end[3] * rest
        dq_next = dot3(v_end, x) + v_end[3] * rest
        z = dot3(z_end, x) + z_end[3] * rest
        q, dq = reference - e_next, dq_next
    return q, dq, z


def dot3(c: np.ndarray, x: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """c[0] x[0] + c[1] x[1] + c[2] x[2], per joint."""
    out = c[0] * x[0]
    out += c[1] * x[1]
    out += c[2] * x[2]
    return out


def reanchor(
    law: Any,
    rows: np.ndarray,
    now: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    z_now: np.ndarray,
    e_v_mean: np.ndarray,
    mean_z: np.ndarray,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The faithful law's integral state corrected by the monitor, and its reading queue.

    ``now`` is (qd_prev, q, dq, acc). A reading over Ktau Kv is compared with what the
    model has for the period it reports (a delayed reading: an older, queued period).
    """
    servo = law.servo
    qd_prev, q, dq, acc = now
    lay = law._layout
    if law.monitor_sampling == "mean":
        offset = rows[8] / law._k - e_v_mean - mean_z  # observed minus modelled mean z
        modelled = e_v_mean + mean_z  # the reading over Ktau Kv, as the model has it
    else:  # one sample's torque, b samples before the period's end, under its reference
        b = 1 + law.monitor_delay_samples
        dt = b * law.servo_period_s
        held = rows[2] if law._steps - b < law.reference_delay_samples else qd_prev
        e_v_last = servo.kp * (held - q + dt * dq) - (dq - dt * acc)
        offset = rows[8] / law._k - e_v_last - (z_now - b * law._dt_ti * e_v_last)
        modelled = e_v_last + (z_now - b * law._dt_ti * e_v_last)
    queue = [rows[lay.monitor_queue + i] for i in range(lay.m)] + [modelled]
    if law.monitor_mix:
        m, mix = law.monitor_delay, law.monitor_mix
        offset = rows[8] / law._k - ((1.0 - mix) * queue[-1 - m] + mix * queue[-2 - m])
    elif lay.m:
        offset = rows[8] / law._k - queue[0]
    z_now = z_now + law._monitor_gain * offset
    # the queued periods share the integral state's error: corrected alike
    return z_now, [value + law._monitor_gain * offset for value in queue[1:]]


def hermite_means(steps: int, period_s: float) -> tuple[float, float, float, float]:
    """Mean over the servo's samples s = j / N, j = 0..N-1, of the cubic Hermite basis.

    The cubic through (q0, T v0) at s = 0 and (q1, T v1) at s = 1, T the controller period
    and N = ``steps`` servo samples in it: the weights of q0, v0, q1 and v1 in its mean.
    """
    sj = np.arange(steps) / steps
    return (
        float(np.mean(2 * sj**3 - 3 * sj**2 + 1)),
        float(np.mean(sj**3 - 2 * sj**2 + sj)) * period_s,
        float(np.mean(-2 * sj**3 + 3 * sj**2)),
        float(np.mean(sj**3 - sj**2)) * period_s,
    )


def probe_linear(law: Any, time_constants: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A faithful law's linear part as matrices: at monitor gain 0, per unit gain, steady.

    ``law.linear_part`` is probed column by column with ``law._monitor_gain`` set to 0,
    1 and the steady gain 1 - exp(-T / ``time_constants``), which it is left at.
    """
    size = law._layout.size * law.n
    probe = np.eye(size)

    def matrix() -> np.ndarray:
        return np.column_stack([law.linear_part(probe[j]).ravel() for j in range(size)])

    law._monitor_gain = np.zeros(law.n)
    at_zero = matrix()
    law._monitor_gain = np.ones(law.n)
    per_gain = matrix() - at_zero
    law._monitor_gain = 1.0 - np.exp(-law.period_s / time_constants)
    return at_zero, per_gain, matrix()


def held_references(
    law: Any, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """What the last period held: its last reference, its mean one, its target, the step.

    Without a part-period delay that is qd_prev, qd_prev, target_prev and no step (None).
    With one (``law.reference_delay_samples`` m > 0), the last period held qd_prev for m
    samples, then the oldest queued reference: its mean reference and target are those
    shares of the two, and the step is their difference. Both linear parts use this
    (:func:`linear_part`, :func:`ffn.control.filtered.linear_part`).
    """
    qd_prev, target_prev = rows[2], rows[7]
    if not law.reference_delay_samples:
        return qd_prev, qd_prev, target_prev, None
    lay = law._layout
    held = rows[lay.references]
    phi = law.reference_delay_samples / law._steps  # the share of qd_prev in the period
    return (
        held,
        phi * qd_prev + (1.0 - phi) * held,
        phi * target_prev + (1.0 - phi) * rows[lay.targets],
        held - qd_prev,
    )


def _rest_and_mean_z(
    law: Any,
    acc: np.ndarray,
    x: tuple[np.ndarray, np.ndarray, np.ndarray],
    step: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The local model's rest torque r over the last period, and its mean integral state.

    Ktau acc = M + r with M = w (e0, v0, z0, r [, step]): the held period's coefficients,
    or (a part-period delay) those of the period whose reference steps at sample m.
    """
    if step is None:
        rest = (law.servo.ktau * acc - dot3(law._w, x)) * law._inv_1_w_r
        return rest, dot3(law._mz, x) + law._mz[3] * rest
    last = law._split["last"]
    w, mz = last["tau"], last["z"]
    rest = (law.servo.ktau * acc - dot3(w, x) - w[4] * step) / (1.0 + w[3])
    return rest, dot3(mz, x) + mz[3] * rest + mz[4] * step


def linear_part(law: Any, state: np.ndarray) -> np.ndarray:
    """A faithful law's linear part from ``state``, readably (FaithfulLaw.linear_part).

    Everything the step computes linearly from its state, in rows of n: the velocity and
    position at the coming period's middle, the last period's mean velocity, the bias and
    integral state now, the external torque's part, e0's and the mean velocity's parts
    without the target, the acceleration, the last period's mean position and velocity,
    the rest torque, then the queued rows (:class:`StateLayout`).
    """
    servo, period, n = law.servo, law.period_s, law.n
    rows = state.reshape(law._layout.size, n)
    q, dq, qd_prev, q_prev, dq_prev, z0, bias, _, _ = rows[: len(STATE)]
    acc = (dq - dq_prev) / period  # the last period's mean acceleration
    # friction and gravity at the middle of the coming period (the servo's samples are
    # held over it: their mean acts as at its middle), extrapolated with acc
    half = 0.5 * period
    dq_mid = dq + half * acc
    q_mid = q + half * dq + (0.5 * half * half) * acc
    # the rest torque r of the local model over the last period, from acc:
    # Ktau acc = M + r with M = w (e0, v0, z0, r)
    w = law._w
    x = (qd_prev - q_prev, dq_prev, z0)
    lay = law._layout
    held, ref_mean, target_then, step = held_references(law, rows)
    rest, mean_z = _rest_and_mean_z(law, acc, x, step)
    # the servo's mean torque M over the last period, from what its samples saw: their
    # mean velocity exactly (the servo's velocity is the backward difference of its
    # position samples), their mean position from the cubic through the period's end
    # states (no model: exact while the acceleration changes linearly over the period),
    # the small integral drift from the local model
    mean_dq = (q - q_prev) / period + (dq_prev - dq) / law._steps
    h = law._hermite
    mean_e = ref_mean - (h[0] * q_prev + h[1] * dq_prev + h[2] * q + h[3] * dq)
    mean = law._k * (servo.kp * mean_e - mean_dq + mean_z)
    # what the local model got wrong, corrected over the next periods (missed_torque)
    bias_now = bias + law.bias_gain * missed_torque(law, mean, target_then, bias)
    # the integral state now: the servo integrates e_v at every sample
    e_v_mean = servo.kp * mean_e - mean_dq
    z_now = z0 + law._dt_ti * law._steps * e_v_mean
    # the monitor re-anchors z slowly (its noise averaged, docs/faithful.md step 4)
    z_now, monitor_queue = reanchor(law, rows, (held, q, dq, acc), z_now, e_v_mean, mean_z)
    # with a transport delay, the reference chosen now acts d periods from now: the
    # local model predicts the state then, through the references already sent
    r_ahead, kept = rest_ahead(law, rows, rest)
    q_ahead, dq_ahead, z_ahead = predict(law, rows, (q, dq, z_now, r_ahead))
    # the momentum balance without friction and gravity (added by step): model-free,
    # Ktau acc - M; model-based, -M (step adds H qdd + h)
    tau_f_part = -mean if law.model_based else servo.ktau * acc - mean
    # e0 = (target - bias - w1 dq - w2 z - w3 r) / w0: its part without the target
    e0_part = -(bias_now + w[1] * dq_ahead + w[2] * z_ahead + w[3] * rest) * law._inv_w_e
    # the coming period's mean velocity, mv (e0, dq, z, r): its part without e0
    mv = law._mv
    dq_mean_part = mv[1] * dq_ahead + mv[2] * z_ahead + mv[3] * rest
    if lay.d:  # friction and gravity where the chosen reference will act
        dq_mid = dq_ahead + half * acc
        q_mid = q_ahead + half * dq_ahead + (0.5 * half * half) * acc
    extra = ([q_ahead] if lay.d else []) + monitor_queue + kept
    return np.stack(
        (
            dq_mid,
            mean_dq,
            q_mid,
            bias_now,
            z_now,
            tau_f_part,
            e0_part,
            dq_mean_part,
            acc,
            0.5 * (q + q_prev),
            0.5 * (dq + dq_prev),
            rest,
            *extra,
        )
    )
