"""Truth profiles: how far the simulated arm is from the controller's model, by name.

A :class:`TruthProfile` is a frozen record of every effect's magnitude, robot-independent
(relative gain errors, delays in controller periods, noise as a fraction of the arm's largest
gravity torque, ...). :func:`build_arm` turns it into a :class:`~ffn.sim.arm.SimulatedArm`
for one robot. The named profiles:

- ``matched``: today's simulator, the law's own model (P-PI servo reading the true state,
  semi-implicit Euler at the servo period, tanh friction, exact period-mean monitor): the
  arm :class:`~ffn.sim.arm.SimulatedArm` builds by default, bit for bit;
- ``typical``: every effect at mid-range;
- ``harsh``: every effect at the end of its range;
- ``random``: every effect drawn uniformly from its range with a seed (:func:`profile`).

Each effect, its range, its typical and harsh values and the source of each number are in
:data:`~ffn.sim.effects.EFFECTS` (and docs/truth.md); :func:`~ffn.sim.truth_values.truth_values`
makes them one robot's numbers. Where a range is signed (gain errors, bias), ``typical``
and ``harsh`` take the sign that leaves the servo's own loop the least stability margin
(higher gains, shorter integral time, longer lags and delays): chosen from the servo's
physics, not from any controller on top.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ffn.errors import ParameterError
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel
from ffn.models.stribeck import StribeckFriction
from ffn.records import Estimates
from ffn.robot import Robot
from ffn.sim.arm import SimulatedArm
from ffn.sim.backend import PhysicsBackend
from ffn.sim.effects import (
    AMBIENT_TEMPERATURE_C,
    BRISTLE_DAMPING_RATIO,
    EFFECTS,
    GEAR_HEAT_CAPACITY_J_K,
    GEAR_THERMAL_RESISTANCE_K_W,
    REFERENCE_TEMPERATURE_C,
    VISCOUS_TEMPERATURE_COEFFICIENT_PER_K,
)
from ffn.sim.elastic import ElasticBackend
from ffn.sim.forces import ForceSource
from ffn.sim.friction import FrictionLaw, GearThermal, LuGreFriction, StaticFriction
from ffn.sim.friction_backend import FrictionBackend
from ffn.sim.monitor import MonitorModel, TorqueMonitor
from ffn.sim.mujoco_backend import INTEGRATORS, MujocoBackend
from ffn.sim.pinocchio_backend import PinocchioBackend
from ffn.sim.sensing import EncoderSensor, MonitorReadout, StateSensor, encoder_step
from ffn.sim.servo import ServoModel
from ffn.sim.servos import DriveServo, true_gains
from ffn.sim.substep import SubsteppedBackend
from ffn.sim.transport import DelayedMonitor
from ffn.sim.truth import true_estimates
from ffn.sim.truth_values import TruthValues, truth_values, without_armature
from ffn.timing import MONITOR_SAMPLINGS, Timing

__all__ = [
    "FRICTIONS",
    "PHYSICS",
    "PROFILES",
    "TruthProfile",
    "build_arm",
    "profile",
    "profile_estimates",
]

#: Physics backends by name.
PHYSICS = ("pinocchio", "mujoco")
#: Friction models by name: ``"tanh"`` the robot's eq. (3) model, ``"lugre"``
#: :class:`~ffn.sim.friction.LuGreFriction` with a warming gear.
FRICTIONS = ("tanh", "lugre")
#: Profile names :func:`profile` knows.
PROFILES = ("matched", "typical", "harsh", "random")


@dataclass(frozen=True)
class TruthProfile:
    """Every effect's magnitude; the defaults are ``matched`` (today's simulator).

    Attributes:
        name: the profile's name.
        seed: the seed of a random draw and of the monitor noise (None: 0 for the noise).
        physics: ``"pinocchio"`` or ``"mujoco"``.
        integrator: the physics' integrator (``"euler"``: semi-implicit; MuJoCo's
            ``"rk4"``, ``"implicitfast"``, ``"implicit"``).
        physics_substeps: physics steps per servo period, at least (:func:`build_arm` adds
            where a stiff mode needs it).
        friction: ``"tanh"`` or ``"lugre"``.
        stiction_ratio: static over Coulomb friction, Fs / Fc.
        stribeck_velocity_rad_s: vs of the Stribeck curve [rad/s].
        presliding_rad: bristle deflection that holds Fs [rad].
        gear_temperature_c: the gears' temperature at the start [°C].
        kp_error: true Kp over documented, less 1.
        kv_error: true Kv over documented, less 1.
        ti_error: true Ti over documented, less 1.
        ktau_error: true motor torque constant over nominal, less 1 (the effective Ktau).
        current_lag_s: current-loop time constant [s].
        encoder_bits: motor encoder bits per turn; None: exact positions.
        gear_ratio: gear ratio behind the encoder.
        velocity_filter_s: time constant of the drive's velocity filter [s].
        reference_delay_periods: reference transport delay [controller periods].
        monitor_delay_periods: monitor delay [controller periods].
        monitor_sampling: ``"mean"``, ``"last"``, or None: as the timing says.
        monitor_noise_fraction: noise σ over the arm's largest gravity torque.
        monitor_bias_fraction: bias over the arm's largest gravity torque.
        monitor_quantum_fraction: monitor resolution over each joint's rated torque.
        gear_elasticity: two-mass joints on arms of :data:`ELASTIC_MIN_JOINTS` joints or
            more whose motors carry :data:`ELASTIC_MIN_MOTOR_SHARE` of each joint's inertia.
        gear_stiffness_scale: gear stiffness over T_rated / :data:`GEAR_TORSION_AT_RATED_RAD`.
        gear_damping_ratio: damping ratio of each gear's local mode.

    """

    name: str = "matched"
    seed: int | None = None
    physics: str = "pinocchio"
    integrator: str = "euler"
    physics_substeps: int = 1
    friction: str = "tanh"
    stiction_ratio: float = 1.0
    stribeck_velocity_rad_s: float = 0.02
    presliding_rad: float = 1e-4
    gear_temperature_c: float = REFERENCE_TEMPERATURE_C
    kp_error: float = 0.0
    kv_error: float = 0.0
    ti_error: float = 0.0
    ktau_error: float = 0.0
    current_lag_s: float = 0.0
    encoder_bits: int | None = None
    gear_ratio: float = 100.0
    velocity_filter_s: float = 0.0
    reference_delay_periods: float = 0.0
    monitor_delay_periods: float = 0.0
    monitor_sampling: str | None = None
    monitor_noise_fraction: float = 0.0
    monitor_bias_fraction: float = 0.0
    monitor_quantum_fraction: float = 0.0
    gear_elasticity: bool = False
    gear_stiffness_scale: float = 1.0
    gear_damping_ratio: float = 0.05

    def __post_init__(self) -> None:
        """Refuse names outside their lists and magnitudes outside what can run."""
        for field, value, known in (
            ("physics", self.physics, PHYSICS),
            ("integrator", self.integrator, INTEGRATORS),
            ("friction", self.friction, FRICTIONS),
        ):
            if value not in known:
                raise ParameterError(f"unknown {field} {value!r}; known: {', '.join(known)}")
        if self.integrator == "rk4" and self.gear_elasticity:
            raise ParameterError(
                "integrator 'rk4' with elastic gears gains energy (the gear torque is held "
                "over each RK4 step); use 'implicitfast' or 'euler'"
            )
        if self.physics == "pinocchio" and self.integrator != "euler":
            raise ParameterError(
                f"the Pinocchio backend integrates with 'euler' only, got {self.integrator!r}"
            )
        if self.monitor_sampling is not None and self.monitor_sampling not in MONITOR_SAMPLINGS:
            raise ParameterError(
                f"unknown monitor_sampling {self.monitor_sampling!r}; "
                f"known: {', '.join(MONITOR_SAMPLINGS)} or None"
            )
        if int(self.physics_substeps) != self.physics_substeps or self.physics_substeps < 1:
            raise ParameterError(
                f"physics_substeps must be a whole number >= 1, got {self.physics_substeps!r}"
            )
        if self.encoder_bits is not None:
            encoder_step(self.encoder_bits, self.gear_ratio)  # ParameterError if out of range
        for field in (
            "stribeck_velocity_rad_s",
            "presliding_rad",
            "gear_ratio",
            "gear_stiffness_scale",
        ):
            if not getattr(self, field) > 0:
                raise ParameterError(f"{field} must be > 0, got {getattr(self, field)}")
        for field in (
            "current_lag_s",
            "velocity_filter_s",
            "reference_delay_periods",
            "monitor_delay_periods",
            "monitor_noise_fraction",
            "monitor_quantum_fraction",
            "gear_damping_ratio",
        ):
            value = getattr(self, field)
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"{field} must be finite and >= 0, got {value}")
        if not self.stiction_ratio >= 1:
            raise ParameterError(f"stiction_ratio must be >= 1, got {self.stiction_ratio}")
        for field in ("kp_error", "kv_error", "ti_error", "ktau_error"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > -1):
                raise ParameterError(f"{field} must be > -1, got {value}")
        if not math.isfinite(self.monitor_bias_fraction):
            raise ParameterError(
                f"monitor_bias_fraction must be finite, got {self.monitor_bias_fraction}"
            )

    def as_dict(self) -> dict[str, Any]:
        """Every field by name, JSON-ready."""
        return dataclasses.asdict(self)


#: What every profile but ``matched`` shares: MuJoCo's implicitfast integrator at 2 physics
#: steps per servo period (or more where a stiff mode needs them), LuGre friction, elastic
#: gears, a gear ratio of 100 behind the encoder. Not RK4: the gear and bristle torques are
#: computed outside MuJoCo and held over a physics step, and RK4 then advances the link's
#: position by h v + h^2 a / 2 with that held torque, which makes the coupled spring gain
#: energy by (ω h)^2 / 2 per step.
_REALISTIC: dict[str, Any] = {
    "physics": "mujoco",
    "integrator": "implicitfast",
    "physics_substeps": 2,
    "friction": "lugre",
    "gear_elasticity": True,
    "gear_ratio": 100.0,
}


def profile(name: str, seed: int | None = None) -> TruthProfile:
    """The named profile; ``random`` draws every effect from its range with ``seed``.

    Raises:
        ParameterError: an unknown name, or ``random`` without a seed.

    """
    if name == "matched":
        return TruthProfile(seed=seed)
    if name in ("typical", "harsh"):
        values = {e.field: getattr(e, name) for e in EFFECTS}
        return TruthProfile(name=name, seed=seed, **_REALISTIC, **values)
    if name == "random":
        if seed is None:
            raise ParameterError("profile 'random' needs a seed (a whole number)")
        rng = np.random.default_rng(seed)
        drawn: dict[str, Any] = {}
        for e in EFFECTS:
            if e.kind == "choice":
                drawn[e.field] = str(e.low[int(rng.integers(len(e.low)))])
            elif e.kind == "integer":
                drawn[e.field] = int(rng.integers(e.low, e.high + 1))
            else:
                drawn[e.field] = float(rng.uniform(e.low, e.high))
        return TruthProfile(name="random", seed=int(seed), **_REALISTIC, **drawn)
    raise ParameterError(f"unknown truth profile {name!r}; known: {', '.join(PROFILES)}")


def _friction_law(robot: Robot, prof: TruthProfile, values: TruthValues) -> FrictionLaw:
    if prof.friction == "tanh":
        return StaticFriction(robot.friction)
    n = robot.nq
    thermal = GearThermal(
        n,
        initial_c=prof.gear_temperature_c,
        ambient_c=AMBIENT_TEMPERATURE_C,
        reference_c=REFERENCE_TEMPERATURE_C,
        coefficient_per_k=VISCOUS_TEMPERATURE_COEFFICIENT_PER_K,
        capacity_j_k=GEAR_HEAT_CAPACITY_J_K,
        resistance_k_w=GEAR_THERMAL_RESISTANCE_K_W,
    )
    return LuGreFriction.from_breakaway(
        robot.friction.coulomb,
        values.static_friction,
        prof.stribeck_velocity_rad_s,
        prof.presliding_rad,
        values.friction_inertia,
        BRISTLE_DAMPING_RATIO,
        robot.friction.viscous,
        n,
        thermal=thermal,
    )


def _backend(robot: Robot, prof: TruthProfile, values: TruthValues) -> PhysicsBackend | None:
    """The physics, or None where it is the default Pinocchio backend."""
    rigid_tanh = prof.friction == "tanh" and not values.elastic
    if prof.physics == "pinocchio" and rigid_tanh and values.physics_substeps == 1:
        return None
    n = robot.nq
    # the rigid-body part: friction inside it only when it is the robot's own, rigid
    friction = robot.friction if rigid_tanh else FrictionModel.zero(n)
    backend: PhysicsBackend
    if prof.physics == "pinocchio":
        link_robot = without_armature(robot) if values.elastic else robot
        backend = PinocchioBackend(link_robot, friction=friction)
    else:
        backend = MujocoBackend(
            robot,
            friction=friction,
            integrator=prof.integrator,
            armature=np.zeros(n) if values.elastic else None,
        )
    if values.elastic:
        backend = ElasticBackend(
            backend, values.motor_inertia, values.gear_stiffness, values.gear_damping
        )
    if not rigid_tanh:
        backend = FrictionBackend(backend, _friction_law(robot, prof, values))
    if values.physics_substeps > 1:
        backend = SubsteppedBackend(backend, values.physics_substeps)
    return backend


def _servo(robot: Robot, prof: TruthProfile, timing: Timing) -> ServoModel | str:
    if not any((prof.kp_error, prof.kv_error, prof.ti_error, prof.ktau_error, prof.current_lag_s)):
        return "ppi"
    gains = true_gains(
        robot.servo, kp_error=prof.kp_error, kv_error=prof.kv_error, ti_error=prof.ti_error
    )
    return DriveServo(
        gains,
        timing.servo_period_s,
        current_lag_s=prof.current_lag_s,
        torque_constant_ratio=1.0 + prof.ktau_error,
    )


def _sensor(
    robot: Robot, prof: TruthProfile, timing: Timing, values: TruthValues
) -> StateSensor | None:
    if prof.encoder_bits is None and prof.velocity_filter_s == 0:
        return None
    return EncoderSensor(
        values.encoder_step, robot.nq, timing.servo_period_s, prof.velocity_filter_s
    )


def _monitor(
    robot: Robot, prof: TruthProfile, timing: Timing, values: TruthValues
) -> MonitorModel | None:
    readout = any(
        (prof.monitor_noise_fraction, prof.monitor_bias_fraction, prof.monitor_quantum_fraction)
    )
    if prof.monitor_sampling is None and not readout and values.monitor_delay_steps == 0:
        return None
    sampling = timing.monitor_sampling if prof.monitor_sampling is None else prof.monitor_sampling
    monitor: MonitorModel = TorqueMonitor(
        robot.servo.monitor_scale, dataclasses.replace(timing, monitor_sampling=sampling)
    )
    if readout:
        monitor = MonitorReadout(
            monitor,
            values.monitor_bias,
            values.monitor_noise,
            values.monitor_quantum,
            seed=0 if prof.seed is None else prof.seed,
        )
    if values.monitor_delay_steps:
        monitor = DelayedMonitor(monitor, values.monitor_delay_steps)
    return monitor


def truth_friction(
    robot: Robot, prof: TruthProfile | str, timing: Timing | None = None
) -> FrictionLaw | None:
    """A fresh instance of the profile's friction, for the ideal eq. (6) arm.

    None where it is the robot's eq. (3) friction, as ``matched`` has it.
    """
    prof = profile(prof) if isinstance(prof, str) else prof
    if prof.friction == "tanh":
        return None
    return _friction_law(robot, prof, truth_values(robot, prof, timing))


def build_arm(
    robot: Robot,
    prof: TruthProfile | str,
    *,
    timing: Timing | None = None,
    force: ForceSource | None = None,
) -> SimulatedArm:
    """The simulated ``robot`` with the effects of ``prof`` (a profile or its name).

    ``matched`` gives exactly ``SimulatedArm(robot, timing=timing, force=force)``. The
    controller's timing (periods) is the caller's; the profile decides what a monitor
    reading holds unless its ``monitor_sampling`` is None.
    """
    prof = profile(prof) if isinstance(prof, str) else prof
    timing = Timing() if timing is None else timing
    values = truth_values(robot, prof, timing)
    return SimulatedArm(
        robot,
        timing=timing,
        servo=_servo(robot, prof, timing),
        force=force,
        backend=_backend(robot, prof, values),
        monitor=_monitor(robot, prof, timing, values),
        sensor=_sensor(robot, prof, timing, values),
        reference_delay_steps=values.reference_delay_steps,
    )


def profile_estimates(robot: Robot, prof: TruthProfile | str) -> Estimates:
    """The profile's true friction and gravity as the drive's monitor reports them [N·m].

    What a perfect identification on the profile's arm would find, in the joint units the
    monitor's readings give (scale x reading): the motor turns a commanded torque into
    ``1 + ktau_error`` times it while the monitor reports the command, so every torque the
    arm needs reads ``1 / (1 + ktau_error)`` of its true value; the monitor's bias adds to
    the gravity offset b; the friction is the truth's steady curve (the Stribeck curve of
    :class:`~ffn.sim.friction.LuGreFriction`, without its bristle dynamics, which no
    function of velocity holds) with the viscous coefficient at the gears' start
    temperature and eq. (3)'s smooth sign. On ``matched`` this is ``true_estimates(robot)``.
    """
    prof = profile(prof) if isinstance(prof, str) else prof
    exact = true_estimates(robot)
    if prof == profile("matched", prof.seed):
        return exact
    values = truth_values(robot, prof, Timing())
    seen = 1.0 / (1.0 + prof.ktau_error)  # a true torque as the monitor reports it
    fr = robot.friction
    truth = _friction_law(robot, prof, values)
    friction: FrictionModel
    if isinstance(truth, LuGreFriction):  # its steady curve at the gears' start temperature
        factor = 1.0 if truth.thermal is None else truth.thermal.viscous_factor
        friction = StribeckFriction.create_stribeck(
            seen * truth.viscous * factor,
            seen * truth.coulomb,
            seen * truth.static,
            truth.stribeck_velocity,
            robot.nq,
            sign_band=fr.sign_band,
        )
    else:
        friction = FrictionModel.create(
            seen * fr.viscous, seen * fr.coulomb, robot.nq, sign_band=fr.sign_band
        )
    g = exact.gravity
    b = seen * g.b + robot.servo.monitor_scale * values.monitor_bias
    gravity = GravityModel.create(g.regressor, seen * g.a, b, g.time_constants)
    return Estimates(friction, gravity)
