"""The faithful law's band limits: where it shapes the servo's torque, and where it does not.

The faithful law (ffn.control.faithful) makes the P-PI servo deliver the torque of (F1) period
by period. On a rigid arm whose servo is the law's model that is exact at every frequency.
A real joint is not rigid: its gear is a spring between the motor, whose encoder the servo
reads, and the link. Above the gear's resonance the motor moves alone, with an inertia J_m
that is a fraction of the joint's, and two parts of the law then act on the motor alone:

- **the servo's velocity damping.** To let the arm move freely the law cancels the servo's
  velocity feedback Ktau Kv dq, at every frequency. The gear's mode then keeps only the gear's
  own damping (a damping ratio of a few per cent), and a period of delay or a filter in the
  drive turns it unstable (a 90-100 Hz oscillation growing over 0.3 s on the KR 6's A2 in
  random truth draws, docs/robustness.md). The law keeps the servo's damping above
  ``damping_corner_hz``: it adds -Ktau Kv HP(dq) to its target, HP a second-order
  Butterworth high-pass of the measured velocity. Below the corner HP falls as (f / fc)^2,
  so that at a hand's frequencies the damping it leaves is (f / fc)^2 of the servo's
  (0.3 % at 3 Hz for fc = 60 Hz).
- **the external-torque feedback of cf < 1.** The model-free estimate Ktau qdd - M reads the
  motor's acceleration; above the gear mode that is (Ktau / J_m - 1) times too large, a loop
  gain far above 1 at (1/cf - 1) = 0.9 (the KR 6 diverged 6-27 ms into forcefree mode at
  cf = 0.5 on all 30 random draws of the earlier Monte-Carlo, docs/robustness.md). The law
  feeds back the estimate through a second-order Butterworth low-pass at
  ``force_filter_hz``, so that the inertia is scaled over a hand's band and not across the
  gear's modes.

Both are off at a corner of 0 (the law before them: exact on the ``matched`` truth). A
corner must lie below the controller's Nyquist frequency.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ffn.errors import ParameterError

__all__ = [
    "DAMPING_CORNER_HZ",
    "DELAYED_DAMPING_CORNER_HZ",
    "FORCE_FILTER_HZ",
    "BandLimits",
    "default_damping_corner",
]

#: Corner [Hz] above which the faithful law keeps the servo's velocity damping. Chosen: 60 Hz,
#: 20x a hand's guiding motion (a few Hz), so that the damping left there is (3/60)^2 = 0.25 %
#: of the servo's, and below the 90-100 Hz gear oscillation the law drove on the KR 6's
#: shoulder in random truth draws. Picked from 30, 40, 60 and 100 Hz on 4-20 random draws
#: (docs/robustness.md; benchmarks/band_limits.py): a choice measured on the truth side.
#: At controller periods where 60 Hz is past half the Nyquist frequency the corner is that.
#: The corner without a reference delay; with one, :data:`DELAYED_DAMPING_CORNER_HZ`.
DAMPING_CORNER_HZ = 60.0
#: The corner [Hz] with one or two periods of reference delay; from three on it falls as
#: 3 / (d + 1) (:func:`default_damping_corner`). Chosen from measurements (docs/robustness.md,
#: "The damping corner at one period of delay"): on 100 random KR 6 draws, 60 Hz at one
#: period let A2 and A3 oscillate at about 40 Hz on the draws with the softest gears (0.64-0.73
#: of their nominal stiffness), between those joints' antiresonances and gear modes, and
#: 40 Hz does not; 40 Hz was already the two-period corner.
DELAYED_DAMPING_CORNER_HZ = 40.0
#: Corner [Hz] of the low-pass on the model-free external-torque estimate of cf < 1. Chosen:
#: 5 Hz, above a hand's deliberate guiding motion (a few Hz), attenuating the estimate 360x
#: at a 95 Hz gear mode. Picked from first-order 50 ms and 200 ms and second-order 2 and
#: 5 Hz on 4-20 random draws (2 and 5 Hz keep the same 18 of 20 KR 6 draws stable at
#: cf = 0.5; 5 Hz costs the rigid MK3S less), docs/robustness.md.
FORCE_FILTER_HZ = 5.0


def default_damping_corner(reference_delay: int) -> float:
    """The default damping corner [Hz] for a reference delay of ``reference_delay`` periods.

    The law realises a target d + 1 periods after it measured what it is built from, so the
    band where it can cancel the servo's damping faithfully shrinks as 1 / (d + 1): from
    three periods on the corner keeps (d + 1) f_c at its two-period value, 3 x 40 Hz. Without
    a delay it is :data:`DAMPING_CORNER_HZ`, with one or two :data:`DELAYED_DAMPING_CORNER_HZ`.
    Measured, not derived (docs/robustness.md, "The realisation error across a delay" and
    "The damping corner at one period of delay"): on the KR 6 with two periods of delay and
    elastic gears 60 Hz trips, 35-50 Hz do not; with one period on soft gears, 60 Hz trips
    and 40 Hz does not.
    """
    if reference_delay == 0:
        return DAMPING_CORNER_HZ
    return DELAYED_DAMPING_CORNER_HZ * min(1.0, 3.0 / (reference_delay + 1))


def _corner(name: str, value: float | None, default: float, period_s: float) -> float:
    """The corner [Hz]: ``value``, or the default capped at half the Nyquist frequency."""
    nyquist = 0.5 / period_s
    if value is None:
        return min(default, 0.5 * nyquist)
    value = float(value)
    if not (np.isfinite(value) and 0.0 <= value < nyquist):
        raise ParameterError(
            f"{name} must be 0 (off) or in (0, {nyquist:g}) Hz (below the Nyquist frequency "
            f"of a {period_s * 1e3:g} ms period), got {value}"
        )
    return value


class BandLimits:
    """The coefficients and the filter states of the two band limits (module docstring).

    Args:
        damping_gain: the servo's velocity damping Ktau Kv per joint [N·m·s/rad].
        period_s: the controller period [s].
        damping_corner_hz: the high-pass corner of the kept damping; None: the default
            for ``reference_delay`` (:func:`default_damping_corner`, at most half the
            Nyquist frequency); 0: off.
        force_filter_hz: the low-pass corner of the external torque's feedback; None:
            ``force_filter_default`` (the same cap); 0: off.
        force_filter_default: that default [Hz] (:data:`FORCE_FILTER_HZ`; a law whose
            estimate uses the arm's H has its own).
        reference_delay: the law's reference delay [controller periods].

    """

    def __init__(
        self,
        damping_gain: np.ndarray,
        period_s: float,
        damping_corner_hz: float | None,
        force_filter_hz: float | None,
        force_filter_default: float = FORCE_FILTER_HZ,
        reference_delay: int = 0,
    ) -> None:
        n = damping_gain.shape[0]
        default = default_damping_corner(reference_delay)
        self.damping_corner_hz = _corner("damping_corner_hz", damping_corner_hz, default, period_s)
        self.force_filter_hz = _corner(
            "force_filter_hz", force_filter_hz, force_filter_default, period_s
        )
        fs = 1.0 / period_s
        self.coef = np.zeros(10 + n)
        self.coef[10:] = damping_gain
        self._zi = np.zeros(2)
        if self.damping_corner_hz > 0:
            b, a = signal.butter(2, self.damping_corner_hz, btype="highpass", fs=fs)
            self.coef[0:5] = (b[0], b[1], b[2], a[1], a[2])
            self._zi = signal.lfilter_zi(b, a)
        if self.force_filter_hz > 0:
            b, a = signal.butter(2, self.force_filter_hz, btype="lowpass", fs=fs)
            self.coef[5:10] = (b[0], b[1], b[2], a[1], a[2])
        #: Filter states: the high-pass's two rows, then the low-pass's two.
        self.state = np.zeros(4 * n)
        self.n = n
        #: The kernel's flag of each limit that is on (1 the damping, 2 the force filter).
        self.damping_flag = 1 if self.damping_corner_hz > 0 else 0
        self.force_flag = 2 if self.force_filter_hz > 0 else 0

    def flags(self, force_gain: float) -> int:
        """The kernel's flags: 1 the damping, 2 the filtered force feedback (cf < 1)."""
        return self.damping_flag | (self.force_flag if force_gain != 0.0 else 0)

    def start(self, dq: np.ndarray) -> None:
        """States as after a long run at velocity ``dq`` with no external torque."""
        n = self.n
        self.state[:] = 0.0
        self.state[:n] = self._zi[0] * dq
        self.state[n : 2 * n] = self._zi[1] * dq
