"""A faithful forcefree law for the P-PI servo: shape the servo's torque, period by period.

The plant of eq. (1), per joint torque vector, is

    H qdd + h = tau_s + tau_f - tau_d - tau_g,

and eq. (6) asks for H qdd + h = tau_f / cf - cd tau_d - cg tau_g. Both hold together when
the servo delivers

    tau_s* = (1 - cd) tau_d + (1 - cg) tau_g + (1/cf - 1) tau_f.           (F1)

For cf = 1 the last term vanishes and (F1) needs no model at all: the law's only job is to
make the P-PI servo produce a chosen torque. It can, because it knows the servo: its gains
Kp, Kv, Ktau, its integral time Ti, its period, and its own past references. Each controller
period it

1. measures what the last period did: its mean acceleration (dq - dq_prev) / T and the
   servo's mean torque M over it, from the mean velocity and position its samples saw;
2. corrects the difference between that M and what it aimed at (BIAS_GAIN);
3. tracks the servo's integral state z, and re-anchors it slowly on the torque monitor
   (the monitor reads the servo's own output, tau_s = Ktau Kv (Kp (qd - q) - dq + z));
4. predicts how the servo torque will drift over the next held period as q, dq and z move,
   with a local model of each joint whose inertia is the servo's own nominal inertia Ktau
   (a servo gain), anchored on the acceleration just measured;
5. chooses the reference qd whose predicted period-mean torque equals tau_s* of (F1), with
   friction and gravity evaluated where they act over that period.

For cf != 1, (F1) needs the external torque tau_f. The model-free estimate is the momentum
balance with the servo's nominal inertia, tau_f_hat = Ktau qdd - M + tau_d + tau_g, whose
error is (Ktau - H) qdd - h: exact inertia scaling is impossible without H. The law's loop
through that estimate has the pole (1/cf - 1) (lambda - 1) for each eigenvalue lambda of
Ktau H^-1, so the model-free law bounds 1/cf - 1 (:data:`MAX_MODEL_FREE_FORCE_GAIN`): the
lightest inertia it realises is ``MODEL_FREE_MIN_CF`` in the directions where Ktau is
right. ``law="faithful-model"`` uses Pinocchio's H(q) qdd + h(q, dq) of the robot model in
the estimate instead (a model-based variant, for comparison). docs/faithful.md derives
all of this and measures it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ffn._validate import scalar, vector, whole
from ffn.control import filtered, fused, kernels, servo_model
from ffn.control.filtered import FilteredModel
from ffn.control.inertia_bound import identified_bound
from ffn.control.law import LawBase, Needs
from ffn.control.reading import monitor_reading
from ffn.control.servo_model import (
    MAX_DELAY_PERIODS,
    OUTPUTS,
    StateLayout,
    hermite_means,
    period_ends,
    period_means,
    probe_linear,
    rest_time_constant,
)
from ffn.control.shaping import FORCE_FILTER_HZ, BandLimits
from ffn.errors import ConfigurationError, ParameterError
from ffn.models.friction import FrictionModel
from ffn.models.servo import ServoGains
from ffn.records import ArmModel, Estimates
from ffn.timing import Timing

__all__ = [
    "BIAS_GAIN",
    "MAX_MODEL_FREE_FORCE_GAIN",
    "MODEL_FREE_MIN_CF",
    "MONITOR_TIME_CONSTANT_S",
    "FaithfulLaw",
]

#: Largest gain 1/cf - 1 of the model-free law's external-torque feedback (F1). The loop's
#: pole is (1/cf - 1) (lambda - 1) for each eigenvalue lambda of Ktau H^-1 (docs/faithful.md).
#: Chosen: 0.9, so that the loop keeps |pole| < 0.9 for any cf as long as the servo's nominal
#: inertia overestimates the arm's by less than a factor 2 in every direction (lambda < 2;
#: the KR 6 at home has lambda 0.67 to 1.93, the MK3S 0.95 to 1.05); a bound of 1 (cf = 0.5
#: in full) drifts the KR 6 8 mm in 10 s at rest at 4 ms (docs/faithful.md, the bound table).
MAX_MODEL_FREE_FORCE_GAIN = 0.9
#: Gain of the correction that makes the measured mean servo torque meet its target, per
#: period. Chosen: 0.5 removes half of a steady error each period (1.4 periods' time constant),
#: and halves a one-period error instead of echoing it, as a deadbeat gain of 1 would on noise.
BIAS_GAIN = 0.5
#: Time constant [s] over which the monitor re-anchors the law's integral state. Chosen:
#: 0.2 s averages the monitor's noise over 200 readings at 1 ms (50 at 4 ms), while the
#: servo's integrator itself moves on the scale of Ti = 0.5 to 0.6 s (section 3.2's T).
MONITOR_TIME_CONSTANT_S = 0.2
#: The lightest inertia factor the model-free law realises (from the gain bound above).
MODEL_FREE_MIN_CF = 1.0 / (1.0 + MAX_MODEL_FREE_FORCE_GAIN)


class FaithfulLaw(LawBase):
    """Torque shaping of the P-PI servo so that the arm follows eq. (6) (module docstring).

    Args:
        servo: the servo's gains, integral time and monitor unit.
        estimates: the friction estimate of eq. (3) and the gravity estimate of eq. (10)
            [SI] (its eq. (11) transient is not used: the law accounts for the servo's
            integrator itself).
        cf, cd, cg: the coefficients of eq. (6).
        timing: the controller and servo periods (the servo period is a servo parameter,
            like its gains) and what the monitor reports.
        reference_delay: controller periods between writing a reference and the servo
            using it (commissioned; the law predicts over them).
        reference_delay_samples: servo samples of delay beyond those whole periods, in
            0..substeps - 1: a reference that arrives part of the way into a period
            (commissioned). The law then aims each reference at the period it is held for.
        monitor_delay: controller periods between a servo period and its reading.
        monitor_mix: the share of the period before in a reading, in [0, 1): a reading
            that lags its period by a fraction of it (a current loop's lag, a delay of a
            few servo periods) holds (1 - mix) of its period and mix of the one before.
        monitor_delay_samples: for a last-sample reading, servo samples of monitor delay
            beyond the whole periods, in 0..substeps - 1: the reading holds the torque of
            the sample that many before the period's last (commissioned).
        velocity_filter_s: the drive's velocity filter [s] (commissioned; 0: the servo
            reads the backward difference of its positions, and dq is the velocity).
        max_force_gain: bound on the model-free external-torque gain 1/cf - 1
            (:data:`MAX_MODEL_FREE_FORCE_GAIN`; :meth:`from_arm_model` lowers it where the
            arm's inertia was identified, ffn.control.inertia_bound).
        bound_note: where ``max_force_gain`` comes from, for the cf_realised warning
            (:attr:`~ffn.control.law.LawBase.bound_note`; empty: the constant or as given).
        bias_gain: the realisation-error correction per period (:data:`BIAS_GAIN`).
        monitor_time_constant_s: how slowly the monitor re-anchors the integral state [s]
            (:data:`MONITOR_TIME_CONSTANT_S`), one value or one per joint.
        average_start: at the start, weigh the readings as a running mean (gain
            1 / (k + 1) at step k) until the steady gain is reached, so that the first
            reading's noise does not stay in the integral state; False (the default, for a
            noise-free monitor) trusts the first reading. :meth:`from_arm_model` turns it on
            where commissioning measured noise.
        damping_corner_hz: above this corner [Hz] the law keeps the servo's own velocity
            damping (ffn.control.shaping); None: the delay's default, 0: off.
        force_filter_hz: the low-pass corner [Hz] of the external-torque feedback of
            cf < 1 (ffn.control.shaping); None: the default, 0: off.
        rest_time_constant_s: the low-pass on the rest torque the prediction across a
            reference delay uses [s]; None: the delay's default
            (:func:`~ffn.control.servo_model.rest_time_constant`), 0: off. Without a
            reference delay nothing is predicted and it does nothing.

    """

    name = "faithful"
    description = (
        "model-free torque shaping of the P-PI servo (servo gains, Ti, monitor, friction, "
        "gravity); exact for cf = 1, inertia scaled with the servo's nominal inertia Ktau"
    )
    needs: ClassVar[Needs] = "documentation"
    _monitor_gain: np.ndarray  # the monitor's re-anchoring gain per step (probe_linear sets it)
    #: The force filter's corner [Hz] when none is given (ffn.control.shaping).
    force_filter_default: ClassVar[float] = FORCE_FILTER_HZ
    _checks_itself = True  # LawBase's tests of the inputs and the result: in _step

    def __init__(
        self,
        servo: ServoGains,
        estimates: Estimates,
        *,
        cf: float,
        cd: float,
        cg: float,
        timing: Timing | None = None,
        reference_delay: int = 0,
        reference_delay_samples: int = 0,
        monitor_delay: int = 0,
        monitor_mix: float = 0.0,
        monitor_delay_samples: int = 0,
        velocity_filter_s: float = 0.0,
        max_force_gain: float = MAX_MODEL_FREE_FORCE_GAIN,
        bound_note: str = "",
        bias_gain: float = BIAS_GAIN,
        monitor_time_constant_s: npt.ArrayLike = MONITOR_TIME_CONSTANT_S,
        average_start: bool = False,
        damping_corner_hz: float | None = None,
        force_filter_hz: float | None = None,
        rest_time_constant_s: float | None = None,
    ) -> None:
        super().__init__(servo, estimates, cf=cf, cd=cd, cg=cg, timing=timing)
        self.reference_delay = whole("reference_delay", reference_delay, MAX_DELAY_PERIODS)
        m = whole("reference_delay_samples", reference_delay_samples, self.timing.substeps - 1)
        self.reference_delay_samples = m
        # the references sent but not yet done with (a fraction: one more, partly used)
        pending = self.reference_delay + (1 if m else 0)
        tr = rest_time_constant(pending, rest_time_constant_s)
        self.rest_time_constant_s = tr
        self._rest_gain = -float(np.expm1(-self.period_s / tr)) if tr > 0 else 1.0
        reading = monitor_reading(self.timing, monitor_delay, monitor_mix, monitor_delay_samples)
        self.monitor_delay, self.monitor_mix, self.monitor_delay_samples = reading
        queued = self.monitor_delay + (1 if self.monitor_mix else 0)
        rest = bool(pending) and tr > 0  # a filtered rest torque to keep
        self._layout = StateLayout(pending, queued, rest)
        self.max_force_gain = scalar("max_force_gain", max_force_gain, nonnegative=True)
        self.bias_gain = scalar("bias_gain", bias_gain, nonnegative=True)
        tm = vector("monitor_time_constant_s", monitor_time_constant_s, servo.n, positive=True)
        self.monitor_time_constant_s = tm
        self.monitor_sampling = self.timing.monitor_sampling
        self.servo_period_s = self.timing.servo_period_s
        self._w, self._me, self._mv, self._mz = period_means(servo, self.timing)
        self._ends = period_ends(servo, self.timing)
        self._split = servo_model.split_period(servo, self.timing, m) if m else None
        self.velocity_filter_s = scalar("velocity_filter_s", velocity_filter_s, nonnegative=True)
        self.filtered = (
            FilteredModel(servo, self.timing, self.velocity_filter_s, m)
            if self.velocity_filter_s > 0
            else None
        )
        if self.filtered is not None:  # the step's e0 and mean-velocity coefficients
            self._w = self.filtered.mean["tau"]
            self._mv = self.filtered.mean["v"]
        self._inv_1_w_r = 1.0 / (1.0 + self._w[3])
        self._steps = self.timing.substeps
        self._hermite = hermite_means(self._steps, self.period_s)
        self._set_force_gain(bound_note)
        self._k = servo.ktau * servo.kv
        self._dt_ti = self.servo_period_s / servo.ti
        self._inv_w_e = 1.0 / self._w[0]
        self.bands = BandLimits(  # the shaping's band limits (ffn.control.shaping)
            self._k, self.period_s, damping_corner_hz, force_filter_hz,
            self.force_filter_default, pending,
        )  # fmt: skip
        self._prepare_kernels()
        self.reset()
        # the step's linear part as one matrix, probed column by column; it is affine in the
        # monitor's gain, so the start (a running mean of the readings, gain 1 / (k + 1)) is
        # the matrices at gains 0 and 1
        self._at_zero, self._per_gain, self._linear = probe_linear(self, tm)
        #: Steps over which the monitor's gain falls as 1 / (k + 1) to its steady value.
        self.start_steps = int(np.ceil(1.0 / self._monitor_gain.min())) if average_start else 0
        # the steady step with eq. (3)'s friction, from this step on: two compiled calls
        plain = self._plain_friction and self._buffer.set_linear(self._linear)
        self._fused_from: float = max(self.start_steps, 1) if plain else math.inf

    def _prepare_kernels(self) -> None:
        """The compiled step's buffer and constants (ffn.control.kernels)."""
        # eq. (10) as GravityModel.torque computes it, Y(q) pi + b, on the law's own data
        self._gravity_model, self._gravity_data, self._gravity_pi = kernels.gravity_parts(
            self.gravity
        )
        wb = self._buffer = kernels.FaithfulBuffer.for_law(self, OUTPUTS)
        self._inv_band: float = self.friction._inv_band  # type: ignore[attr-defined]
        # the estimate's extra terms and the band limits' arrays: the buffer's, which
        # ffn.control.fused reads
        self._extra = wb.extra
        wb.fz[:], wb.coef[:] = self.bands.state, self.bands.coef
        self.bands.state, self.bands.coef = wb.fz, wb.coef
        self._zero = np.zeros(self.n)
        self._flat_regressor = self.n == 1
        self._plain_friction = type(self.friction) is FrictionModel  # the kernels' eq. (3)

    def _set_force_gain(self, note: str) -> None:
        """The gain 1/cf - 1 on the external-torque estimate: bounded without a model."""
        if not isinstance(note, str):
            raise ParameterError(f"bound_note must be a str, got {note!r:.80}")
        self.bound_note = note
        model = self._inertia_model()
        self.model_based = model is not None
        force_gain = 1.0 / self.cf - 1.0
        if model is None:
            force_gain = min(force_gain, self.max_force_gain)
            self._model0 = None
            self._data0 = None
        else:
            if model.nv != self.servo.n:
                raise ConfigurationError(
                    f"the model has {model.nv} joints, the servo has {self.servo.n}"
                )
            self._model0 = pin.Model(model)
            self._model0.gravity = pin.Motion.Zero()
            self._data0 = self._model0.createData()
        #: The gain 1/cf - 1 applied to the external-torque estimate, after any bound.
        self.force_gain = force_gain
        self.cf_realised = 1.0 / (1.0 + force_gain)

    @classmethod
    def from_arm_model(
        cls, model: ArmModel, *, cf: float, cd: float, cg: float, **tuning: Any
    ) -> FaithfulLaw:
        """The law on what identification measured, with its delays predicted over.

        Noisy monitor: averaged from the start; identified inertia: the gain's bound.
        """
        noisy = model.noise_sigma is not None and bool(np.any(model.noise_sigma > 0))
        measured: dict[str, Any] = {
            "average_start": noisy,
            "monitor_mix": model.monitor_mix,
            "monitor_delay_samples": model.monitor_delay_samples,
            "velocity_filter_s": model.velocity_filter_s,
        }
        free = cls.needs == "documentation" and "max_force_gain" not in tuning
        bound = identified_bound(model, cf, MAX_MODEL_FREE_FORCE_GAIN) if free else {}
        return cls(
            model.servo,
            model.estimates,
            cf=cf,
            cd=cd,
            cg=cg,
            timing=model.timing,
            reference_delay=model.reference_delay,
            reference_delay_samples=model.reference_delay_samples,
            monitor_delay=model.monitor_delay,
            **(measured | bound | tuning),
        )

    def _inertia_model(self) -> pin.Model | None:
        """The robot model whose H and h the estimate uses: none for the model-free law."""
        return None

    def reset(self) -> None:
        """Forget the past: the next step starts as if the arm rested holding its reading."""
        self._started = False
        self._steps_done = 0
        self._sent: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        n = self.n
        self._buffer.state[:] = 0.0  # the past the next step reads (StateLayout)
        self._buffer.gprev[:] = 0.0
        self.bands.state[:] = 0.0
        #: The last external-torque estimate [N·m] (the previous period's mean).
        self.tau_f_hat = np.zeros(n)

    def linear_part(self, state: np.ndarray) -> np.ndarray:
        """Everything the step computes linearly from ``state`` (:class:`_Layout` order).

        Returns (12 + [1 if a reference delay] + monitor delay, n) rows. The step is this
        linear map (built once into a matrix) plus two or three friction evaluations and one
        gravity evaluation; :func:`ffn.control.servo_model.linear_part` is its readable form
        (with a velocity filter, :func:`ffn.control.filtered.linear_part`).
        """
        if self.filtered is not None:
            return filtered.linear_part(self, state)
        return servo_model.linear_part(self, state)

    def _step(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> np.ndarray:
        k = self._steps_done
        if k < self._fused_from:  # the start, or another friction model: the slower path
            if not kernels.inputs_within(q, dq, tau_monitor, self._inv_monitor_limit):
                self._refuse(q, dq, tau_monitor)
            qd = self._step_parts(q, dq, tau_monitor)
            if not math.isfinite(qd.dot(qd)):
                self._non_finite_command(qd, q, dq, tau_monitor)
            return qd
        # a steady step with eq. (3)'s friction: compiled calls before and after Pinocchio's
        # regressor (ffn.control.fused), with LawBase's tests of the inputs and the result
        wb, inv_band = self._buffer, self._inv_band
        if not fused.faithful_enter(
            wb.buf, wb.idx, q, dq, tau_monitor, self._inv_monitor_limit, inv_band
        ):  # nothing changed yet
            self._refuse(q, dq, tau_monitor)  # raises unless every joint is within its limit
            fused.faithful_enter(wb.buf, wb.idx, q, dq, tau_monitor, self._zero, inv_band)
        self._steps_done = k + 1
        regressor = pin.computeJointTorqueRegressor(
            self._gravity_model, self._gravity_data, wb.q_mid, self._zero, self._zero
        )
        if self._flat_regressor:  # Pinocchio returns a one-joint arm's regressor row flat
            regressor = regressor.reshape(1, -1)
        flags, force_gain = (4 if self._layout.d else 0), self.force_gain
        if force_gain != 0.0:  # the external-torque estimate's terms beyond the kernel's
            flags = self._estimate_terms(flags)
        qd = np.empty(self.n)
        squares = fused.faithful_leave(
            wb.buf, wb.idx, regressor, qd, 1.0 - self.cd, 1.0 - self.cg, force_gain, flags,
            self.bands.flags(force_gain), inv_band,
        )  # fmt: skip
        if not math.isfinite(squares):
            self._non_finite_command(qd, q, dq, tau_monitor)
        if force_gain != 0.0:
            self.tau_f_hat = wb.tfh.copy()
        self._sent = (q if not self._layout.d else wb.q_ahead, wb.e0_part, qd)
        return qd

    def _step_parts(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> np.ndarray:
        """The start and another friction model's steps: kernels with NumPy in between."""
        # the arithmetic runs in compiled kernels (ffn.control.kernels), operation for
        # operation as the readable step of tests/test_perf_equivalence.py; NumPy does the
        # matrix products and tanh, Pinocchio the gravity regressor
        wb = self._buffer
        if self._started:
            kernels.faithful_begin(wb.buf, wb.idx, q, dq, tau_monitor)
        else:
            self._start(q, dq, tau_monitor)
        k = self._steps_done
        self._steps_done = k + 1
        if k < self.start_steps and k > 0:
            gain = np.maximum(1.0 / (k + 1), self._monitor_gain)
            np.dot(self._at_zero, wb.state, out=wb.out_flat)
            wb.out += (self._per_gain @ wb.state).reshape(-1, self.n) * gain
        else:
            np.dot(self._linear, wb.state, out=wb.out_flat)
        # friction (eq. (3)) at the coming period's middle and at the last period's measured
        # mean velocity; gravity (eq. (10)) at the coming period's middle
        inv_band, plain = self._inv_band, self._plain_friction
        if not plain:  # another friction model than eq. (3)'s: its own torque
            frictions = self.friction.torque(wb.out[:2])
            wb.fric[:], wb.fric1[:] = frictions
        elif inv_band:
            np.multiply(wb.friction_velocities, inv_band, out=wb.t2)
            np.tanh(wb.t2, out=wb.t2)
        else:
            np.sign(wb.friction_velocities, out=wb.t2)
        regressor = pin.computeJointTorqueRegressor(
            self._gravity_model, self._gravity_data, wb.q_mid, self._zero, self._zero
        )
        if self._flat_regressor:  # Pinocchio returns a one-joint arm's regressor row flat
            wb.gy[:] = regressor @ self._gravity_pi
        else:
            np.dot(regressor, self._gravity_pi, out=wb.gy)
        flags = (4 if self._layout.d else 0) | (0 if plain else 8)
        force_gain = self.force_gain
        if force_gain != 0.0:  # the external-torque estimate's terms beyond the kernel's
            flags = self._estimate_terms(flags)
        one_cd, bands = 1.0 - self.cd, self.bands
        shape = bands.flags(force_gain)
        kernels.faithful_middle(
            wb.buf, wb.idx, self._extra, one_cd, 1.0 - self.cg,
            0.0 if shape & 2 else force_gain, flags, inv_band,
        )  # fmt: skip
        if shape:  # the band limits move the target (ffn.control.shaping)
            kernels.faithful_shape(
                wb.buf, wb.idx, bands.state, bands.coef, force_gain, shape, inv_band
            )
        # friction at the period's mean velocity that this e0 gives, once more
        if not plain:
            wb.t1[:] = self.friction.torque(wb.dqm)
        elif inv_band:
            np.tanh(wb.x, out=wb.t1)
        else:
            np.sign(wb.x, out=wb.t1)
        if force_gain != 0.0:
            self.tau_f_hat = wb.tfh.copy()
        qd = np.empty(self.n)
        kernels.faithful_finish(wb.buf, wb.idx, one_cd, qd, not plain)
        self._sent = (q if not self._layout.d else wb.q_ahead, wb.e0_part, qd)
        return qd

    def _estimate_terms(self, flags: int) -> int:
        """A delayed period's gravity and a model's H qdd + h, for the kernel's estimate."""
        wb, n, extra = self._buffer, self.n, self._extra
        if self._layout.d:  # gravity at the middle of the (delayed) period computed for
            flags = (flags & ~4) | 1
            extra[:n] = self.gravity.torque(wb.out[9])
        if self._model0 is not None:
            flags |= 2
            extra[n:] = pin.rnea(self._model0, self._data0, wb.out[9], wb.out[10], wb.out[8])
        return flags

    def _start(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> None:
        """The first period: the arm rested, the servo settled holding the monitor's torque."""
        # the monitor in joint units (scale x reading): it sets the servo's integral state at
        # the first period and re-anchors it slowly after (docs/faithful.md, step 4); e_v = 0
        # at rest, so tau_s = Ktau Kv z: the past is that rest
        tau_s = self.servo.monitor_scale * tau_monitor
        n, state = self.n, self._buffer.state
        z0 = tau_s / self._k
        for i, value in enumerate((q, dq, q, q, dq, z0, np.zeros(n), tau_s, tau_s)):
            state[i * n : (i + 1) * n] = value
        self._layout.fill_queues(state, n, q, tau_s, z0)
        self._buffer.gprev[:] = tau_s
        self.bands.start(dq)
        self._started = True

    def external_torque_estimate(self) -> np.ndarray:
        """The external torque over the last period [N·m], model-free.

        Ktau qdd - M + tau_d + tau_g: what a supervisor or a mode layer may read to tell a
        hand from rest.
        """
        if self.force_gain != 0.0 or self._sent is None:
            return np.array(self.tau_f_hat)
        tau = self._buffer.tfh.copy()  # without the delayed gravity, computed only if asked
        if self._layout.d:
            tau += self.gravity.torque(self._buffer.out[9])
        return tau

    def amend(self, qd_sent: np.ndarray) -> None:
        """Track the arm as if the last step had chosen ``qd_sent`` [rad].

        The target it stands for is the torque the local model predicts for it (the step's
        e0 = e0_part + target / w0, inverted), so the next step measures its realisation
        against what was really asked of the servo.
        """
        if self._sent is None:
            raise ParameterError("amend() needs a step first")
        sent = np.asarray(qd_sent, dtype=float)
        q_ahead, e0_part, qd = self._sent
        if sent.shape != qd.shape or not np.isfinite(sent).all():
            raise ParameterError(f"qd_sent must be {self.n} finite values, got {sent.tolist()}")
        if np.array_equal(sent, qd):
            return
        target = (sent - q_ahead - e0_part) / self._inv_w_e
        n, state, lay = self.n, self._buffer.state, self._layout
        if lay.d:  # a delayed period's slot holds the target less its correction
            target = target - state[6 * n : 7 * n]
        ref_slot = 2 if not lay.d else lay.references + lay.d - 1
        target_slot = 7 if not lay.d else lay.targets + lay.d - 1
        state[ref_slot * n : (ref_slot + 1) * n] = sent
        state[target_slot * n : (target_slot + 1) * n] = target
        self._sent = (q_ahead, e0_part, sent.copy())
