"""What a forcefree law is: the :class:`Law` protocol, and a base that checks its inputs.

A law runs once per controller period on what an industrial controller sees: joint positions,
velocities and the servo's torque monitor; it returns the position reference for the next
period. What it may know besides is declared in :attr:`Law.needs`:

- ``"documentation"``: the servo's documentation (gains, integral time, periods, monitor
  unit) and the friction and gravity estimates: a model-free law in the paper's sense;
- ``"identified"``: also inertial parameters identified on the arm itself (model-based
  from identification: ``dynamics=``, :func:`ffn.ident.identify_dynamics`);
- ``"model"``: also a robot model's inertias (a model-based law, labelled as such);
- ``"oracle"``: also the simulator's exact external torque (not realisable on a real arm;
  for checking algebra only).
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from ffn._validate import frozen, scalar
from ffn.control.kernels import inputs_within
from ffn.control.limits import (
    COMMAND_STEP_FACTOR,
    MONITOR_FAULT_EFFORT_FACTOR,
    MONITOR_FAULT_FOLLOWING_ERROR_RAD,
    CommandLimits,
    coefficient_cf,
)
from ffn.errors import FfnWarning, MonitorFaultError, ParameterError
from ffn.models.servo import ServoGains
from ffn.records import ArmModel, Estimates
from ffn.timing import Timing

__all__ = ["NEEDS", "Law", "LawBase", "Needs"]

_FLOAT = np.dtype(float)
_NDARRAY = np.ndarray  # (a module name: the step's type test reads it faster than np.ndarray)

Needs = Literal["documentation", "identified", "model", "oracle"]
#: Every kind of knowledge a law may declare it needs, least first.
NEEDS: tuple[Needs, ...] = ("documentation", "identified", "model", "oracle")


@runtime_checkable
class Law(Protocol):
    """A forcefree law: reset, then one step per controller period."""

    @property
    def name(self) -> str:
        """The registry name."""
        ...

    @property
    def description(self) -> str:
        """One line for people."""
        ...

    @property
    def needs(self) -> Needs:
        """What it needs beyond q, dq and the monitor (module docstring)."""
        ...

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def cf_realised(self) -> float:
        """The inertia coefficient the law realises (cf, unless a bound of the law acts)."""
        ...

    def reset(self) -> None:
        """Forget the past: the next step starts as if the arm rested holding its reading."""
        ...

    def step(self, q: npt.ArrayLike, dq: npt.ArrayLike, tau_monitor: npt.ArrayLike) -> np.ndarray:
        """The position reference qd [rad] for the next period.

        Args:
            q: joint positions [rad].
            dq: joint velocities [rad/s].
            tau_monitor: the servo's torque monitor [monitor unit].

        """
        ...


#: A law may also have ``amend(qd_sent)``: the reference actually sent after its last step,
#: if not its own (a supervisor capped it, a mode held some joints, a position mode drove the
#: arm while the law only watched). A law that predicts the servo then tracks the arm as if
#: it had chosen ``qd_sent``, so that its next step continues without a bump. The loop calls
#: it when present; it is not part of the protocol, so a law without memory of its
#: references needs none.


class LawBase:
    """Common construction, input checks and bounds of the project's laws.

    Args:
        servo: the servo's documentation: gains, integral time, monitor unit.
        estimates: the friction and gravity estimates.
        cf: inertia coefficient of eq. (6), > 0.
        cd: friction coefficient of eq. (6), >= 0.
        cg: gravity coefficient of eq. (6), >= 0.
        timing: the controller and servo periods and the monitor's sampling.

    A subclass implements :meth:`_step` on checked float arrays. What :meth:`step` adds:

    - inputs checked before any state changes (shape, real dtype, finite), so that a
      rejected step leaves the law as it was;
    - a reading beyond :attr:`monitor_limit` is a :class:`~ffn.errors.MonitorFaultError`;
    - with :meth:`set_limits` (or ``make_law(limits=...)``), the reference moves at most
      :attr:`max_reference_step_rad` per period: when that bound acts, the reference is
      bounded, the law is told through :meth:`amend`, :attr:`bounded_steps` counts it and
      the first time after a reset a :class:`~ffn.errors.FfnWarning` says so.

    A subclass that realises another cf than the one asked sets :attr:`cf_realised`; the
    base then warns (:class:`~ffn.errors.FfnWarning`). The base's part of :meth:`reset` and
    :meth:`amend` (the bound's memory) runs whether or not a subclass's own ``reset`` and
    ``amend`` call ``super()``.

    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    needs: ClassVar[Needs] = "documentation"
    #: Why a bound of the law acts where the law was told (a sentence the cf_realised
    #: warning adds, e.g. the identified inertia, ffn.control.inertia_bound); empty: no note.
    bound_note: str = ""
    #: Whether :meth:`_step` tests its inputs and its result itself, to save the base's
    #: compiled call: ``inputs_within`` (and :meth:`_refuse` if it fails) before any state
    #: changes, and :meth:`_non_finite_command` for a result whose sum of squares is not
    #: finite.
    _checks_itself: ClassVar[bool] = False

    def __init__(
        self,
        servo: ServoGains,
        estimates: Estimates,
        *,
        cf: float,
        cd: float,
        cg: float,
        timing: Timing | None = None,
    ) -> None:
        if not isinstance(servo, ServoGains):
            raise ParameterError(
                f"servo must be a ffn.models.ServoGains (a robot's .servo), got {_short(servo)}"
            )
        if not isinstance(estimates, Estimates):
            raise ParameterError(f"estimates must be a ffn.Estimates, got {_short(estimates)}")
        self.cf = coefficient_cf(cf)
        self.cd = scalar("cd", cd, nonnegative=True)
        self.cg = scalar("cg", cg, nonnegative=True)
        self.timing = Timing() if timing is None else timing
        if not isinstance(self.timing, Timing):
            raise ParameterError(f"timing must be a ffn.Timing, got {timing!r}")
        n = servo.n
        friction, gravity = estimates.friction, estimates.gravity
        for what, m in (("friction", friction.n), ("gravity", gravity.regressor.nq)):
            if m != n:
                raise ParameterError(f"{what} estimate has {m} joints, the servo has {n}")
        self.servo = servo
        self.friction = friction
        self.gravity = gravity
        self.n = n
        self.cf_realised = self.cf
        self._shape = (n,)
        self.limits: CommandLimits | None = None
        self._apply_limits(None)
        LawBase._reset_bounds(self)

    @property
    def cf_realised(self) -> float:
        """The inertia coefficient the law realises: cf, unless a bound of the law acts."""
        return self._cf_realised

    @cf_realised.setter
    def cf_realised(self, value: float) -> None:
        realised = float(value)
        self._cf_realised = realised
        if math.isclose(realised, self.cf, rel_tol=1e-9):
            return
        if realised > self.cf:
            text = (
                f"law {self.name!r}: cf = {self.cf:g} is below the lowest cf it realises; "
                f"it runs with cf_realised = {realised:.4g}"
            )
            if self.bound_note:
                text += f" ({self.bound_note})"
        else:
            text = f"law {self.name!r} realises cf_realised = {realised:.4g}, not cf = {self.cf:g}"
        warnings.warn(text, FfnWarning, stacklevel=3)

    @classmethod
    def from_arm_model(
        cls, model: ArmModel, *, cf: float, cd: float, cg: float, **tuning: Any
    ) -> LawBase:
        """The law built from what identification measured (servo, timing, estimates).

        A law that predicts the servo also takes the measured delays
        (:class:`~ffn.control.faithful.FaithfulLaw` overrides this).
        """
        return cls(model.servo, model.estimates, cf=cf, cd=cd, cg=cg, timing=model.timing, **tuning)

    @property
    def period_s(self) -> float:
        """Controller period [s]."""
        return self.timing.controller_period_s

    def set_limits(self, limits: CommandLimits | None) -> None:
        """Bound readings and references by what the joints can do (None: the servo's own).

        Call it before the first step (``make_law(limits=...)`` does). Without limits, only
        the servo documentation's bound on the monitor (:data:`MONITOR_FAULT_FOLLOWING_ERROR_RAD`)
        applies and the reference is not bounded.
        """
        if limits is not None:
            if not isinstance(limits, CommandLimits):
                raise ParameterError(
                    f"limits must be a ffn.control.CommandLimits, got {_short(limits)}"
                )
            if limits.n != self.n:
                raise ParameterError(f"limits are for {limits.n} joints, the law has {self.n}")
        self._apply_limits(limits)

    def set_coefficients(self, cf: float, cd: float, cg: float) -> None:
        """Change eq. (6)'s coefficients between two steps, the law's state kept.

        For a law whose step reads ``cd``, ``cg`` and ``force_gain`` (1/cf - 1 on its
        external-torque estimate, bounded by ``max_force_gain`` unless it is ``model_based``)
        in its target torque only, as the faithful law does; ParameterError for any other.
        The target torque moves at once: ramp the coefficients to avoid a bump
        (``ffn.runtime.ModeController.set_coefficients``).
        """
        cf = coefficient_cf(cf)
        cd = scalar("cd", cd, nonnegative=True)
        cg = scalar("cg", cg, nonnegative=True)
        model_based = bool(getattr(self, "model_based", False))
        bound = getattr(self, "max_force_gain", None)
        if not hasattr(self, "force_gain") or (bound is None and not model_based):
            raise ParameterError(f"law {self.name!r} cannot change its coefficients online")
        gain = 1.0 / cf - 1.0
        if not model_based:
            gain = min(gain, float(bound))  # type: ignore[arg-type]
        self.cf, self.cd, self.cg = cf, cd, cg
        self.force_gain = gain
        self.cf_realised = 1.0 / (1.0 + gain)

    def _apply_limits(self, limits: CommandLimits | None) -> None:
        servo = self.servo
        torque = servo.ktau * servo.kv * servo.kp * MONITOR_FAULT_FOLLOWING_ERROR_RAD
        why = "Ktau Kv Kp x pi rad of following error"
        step = None
        if limits is not None:
            effort = MONITOR_FAULT_EFFORT_FACTOR * limits.effort_nm
            if (effort < torque).any():
                why = f"{MONITOR_FAULT_EFFORT_FACTOR:g} x its effort limit"
            torque = np.minimum(torque, effort)
            step = COMMAND_STEP_FACTOR * limits.velocity_rad_s * self.period_s
            if not np.isfinite(step).any():
                step = None
        self.limits = limits
        #: The largest reading accepted per joint [monitor unit]; beyond it, a MonitorFaultError.
        self.monitor_limit = frozen(torque / servo.monitor_scale)
        self._monitor_why = why
        self._inv_monitor_limit = 1.0 / self.monitor_limit
        #: The largest move of the reference per period and joint [rad], or None: unbounded.
        self.max_reference_step_rad = None if step is None else frozen(step)
        self._inv_step = None if step is None else 1.0 / step

    def _reset_bounds(self) -> None:
        """The base's part of a reset: the bound forgets the last reference."""
        self._last_qd: np.ndarray | None = None
        #: Steps whose reference the velocity bound changed, since the last reset.
        self.bounded_steps = 0
        self._bound_warned = False

    def _amend_bounds(self, qd_sent: np.ndarray) -> None:
        """The base's part of an amend: the bound continues from the reference sent."""
        if self._last_qd is not None:
            self._last_qd = np.array(qd_sent, dtype=float)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Keep the base's part of ``reset`` and ``amend`` in a subclass that overrides them."""
        super().__init_subclass__(**kwargs)
        own_reset = cls.__dict__.get("reset")
        if own_reset is not None and not getattr(own_reset, "_keeps_bounds", False):

            @functools.wraps(own_reset)
            def reset(self: LawBase) -> None:
                LawBase._reset_bounds(self)
                own_reset(self)

            reset._keeps_bounds = True  # type: ignore[attr-defined]
            setattr(cls, "reset", reset)  # noqa: B010
        own_amend = cls.__dict__.get("amend")
        if own_amend is not None and not getattr(own_amend, "_keeps_bounds", False):

            @functools.wraps(own_amend)
            def amend(self: LawBase, qd_sent: np.ndarray) -> None:
                own_amend(self, qd_sent)
                LawBase._amend_bounds(self, qd_sent)

            amend._keeps_bounds = True  # type: ignore[attr-defined]
            setattr(cls, "amend", amend)  # noqa: B010

    def reset(self) -> None:
        """Forget the past (a law with no state has nothing to forget)."""
        self._reset_bounds()

    def step(self, q: npt.ArrayLike, dq: npt.ArrayLike, tau_monitor: npt.ArrayLike) -> np.ndarray:
        """One controller period: the position reference qd [rad] from the measurements.

        Args:
            q: joint positions [rad].
            dq: joint velocities [rad/s].
            tau_monitor: the servo's torque monitor [monitor unit].

        Raises:
            ParameterError: an input of the wrong shape or type, or not finite; the law's
                state is then unchanged.
            MonitorFaultError: a reading beyond :attr:`monitor_limit`; the state is unchanged.

        """
        shape = self._shape
        if not (  # the fast path of every closed-loop step: float arrays of the right shape
            type(q) is type(dq) is type(tau_monitor) is _NDARRAY
            and q.dtype is dq.dtype is tau_monitor.dtype is _FLOAT
            and q.shape == dq.shape == tau_monitor.shape == shape
        ):
            q = self._check("q", q)
            dq = self._check("dq", dq)
            tau_monitor = self._check("tau_monitor", tau_monitor)
        # one cheap test of all three: a NaN or inf shows in the sums of squares, and a
        # reading within its limits on every joint keeps sum((tau / limit)^2) <= 1; a
        # sufficient test, the slow path decides joint by joint
        checked = self._checks_itself
        if not checked and not inputs_within(q, dq, tau_monitor, self._inv_monitor_limit):
            self._refuse(q, dq, tau_monitor)
        qd = self._step(q, dq, tau_monitor)
        inv_step = self._inv_step
        if inv_step is None:
            if not checked and not math.isfinite(qd.dot(qd)):
                self._non_finite_command(qd, q, dq, tau_monitor)
            return qd
        last = self._last_qd
        if last is None:  # the first step after a reset: nothing to bound against
            if not checked and not math.isfinite(qd.dot(qd)):
                self._non_finite_command(qd, q, dq, tau_monitor)
        else:
            # sum((move / bound)^2) <= 1 puts every joint within its bound; past it (or a
            # NaN) the slow path looks joint by joint
            s = (qd - last) * inv_step
            if not s.dot(s) <= 1.0:
                if not np.isfinite(qd).all():
                    self._non_finite_command(qd, q, dq, tau_monitor)
                qd = self._bound(qd, last)
        self._last_qd = qd
        return qd

    def amend(self, qd_sent: np.ndarray) -> None:
        """The reference actually sent after the last step: the bound continues from it."""
        self._amend_bounds(qd_sent)

    def _step(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _refuse(self, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray) -> None:
        """Raise for a non-finite input or a reading beyond its limit; else return."""
        for name, value in (("q", q), ("dq", dq), ("tau_monitor", tau_monitor)):
            if not np.isfinite(value).all():
                raise ParameterError(f"{name} must be finite, got {value.tolist()}")
        over = np.abs(tau_monitor) > self.monitor_limit
        if over.any():
            j = int(np.argmax(over))
            reading, limit = float(tau_monitor[j]), float(self.monitor_limit[j])
            raise MonitorFaultError(
                f"monitor fault on joint {j + 1}: reading {reading:.4g}, beyond the {limit:.4g} "
                f"the servo can deliver ({self._monitor_why}, in monitor units)",
                joint=j,
                value=reading,
                limit=limit,
            )
        with np.errstate(over="ignore"):  # the fast path has warned of the overflow once
            large = not math.isfinite(q.dot(q) + dq.dot(dq))
        if large:
            raise ParameterError(
                f"inputs too large to compute with: q={q.tolist()}, dq={dq.tolist()}"
            )

    def _non_finite_command(
        self, qd: np.ndarray, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray
    ) -> None:
        # the step has run: its state may hold the non-finite values, so it starts afresh
        self.reset()
        raise ParameterError(
            f"law {self.name!r} computed a reference that is not finite or too large to "
            f"compute with, {qd.tolist()}, from finite inputs q={q.tolist()}, "
            f"dq={dq.tolist()}, tau_monitor={tau_monitor.tolist()} (an estimate or a "
            "coefficient too large, or the inputs); the law was reset"
        )

    def _bound(self, qd: np.ndarray, last: np.ndarray) -> np.ndarray:
        """``qd`` moved at most :attr:`max_reference_step_rad` from ``last``, told to the law."""
        step = self.max_reference_step_rad
        assert step is not None
        move = qd - last
        over = np.abs(move) > step
        if not over.any():
            return qd
        bounded = last + np.clip(move, -step, step)
        self.bounded_steps += 1
        if not self._bound_warned:
            self._bound_warned = True
            j = int(np.argmax(over))
            warnings.warn(
                f"law {self.name!r}: the reference moved {move[j]:.4g} rad on joint {j + 1} "
                f"in one period, more than the joint can ({COMMAND_STEP_FACTOR:g} x its "
                f"velocity limit x the period = {step[j]:.4g} rad); bounded (bounded_steps "
                "counts every such period)",
                FfnWarning,
                stacklevel=3,
            )
        self.amend(bounded)
        return bounded

    def _check(self, name: str, value: npt.ArrayLike) -> np.ndarray:
        if type(value) is np.ndarray and value.shape == self._shape and value.dtype == float:
            return value  # the fast path of every closed-loop step
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError) as err:  # ragged sequences
            raise ParameterError(
                f"{name} must be {self.n} real numbers, got {_short(value)}"
            ) from err
        if arr.dtype.kind not in "iuf":
            raise ParameterError(
                f"{name} must be real numbers, got dtype {arr.dtype} ({_short(value)})"
            )
        if arr.shape != self._shape:
            raise ParameterError(f"{name} must have length {self.n}, got shape {arr.shape}")
        return arr.astype(float)


def _short(value: object) -> str:
    text = " ".join(repr(value).split())  # one line, also for an array's repr
    return text if len(text) <= 60 else text[:57] + "..."
