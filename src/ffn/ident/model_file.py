"""The identified model on disk: a JSON file that ``ffn demo --model`` and the library load.

JSON, not TOML, because the standard library writes it (tomllib only reads). SI units inside;
the monitor-unit figures sit beside them for people.

A model is only valid for the arm it was identified on, with the servo documentation it was
identified against: the file records the robot's name, its joint names, its monitor scale
and its documented servo (``"documentation"``), and loading refuses a file whose record
differs from the robot given (a ``ur5`` model for a ``ur10``, whose joints have the same
names, or a model made before the servo's documentation changed). Every table and number is
checked for its type and size, so that a damaged file is a
:class:`~ffn.errors.ConfigurationError` naming the key, never a ``TypeError``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ffn._validate import frozen
from ffn.control.servo_model import MAX_DELAY_PERIODS
from ffn.errors import ConfigurationError, FfnError, FileError, ParameterError
from ffn.files import atomic_write_text
from ffn.ident.dynamics_params import IdentifiedDynamics
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel
from ffn.models.servo import ServoGains
from ffn.models.stribeck import StribeckFriction
from ffn.records import ArmModel, Estimates
from ffn.robot import Robot
from ffn.timing import Timing

__all__ = ["FORMAT", "FORMAT_STRIBECK", "load_estimates", "load_model", "save_model"]

#: The file's format tag. Version 2 adds the commissioned servo (``"servo"``) and the
#: documented servo the model was identified against (``"documentation"``).
FORMAT = "ffn-identified-model/2"
#: The tag of a file whose friction has the Stribeck rise (``friction.static``,
#: ``friction.stribeck_velocity``, ``friction.exponent``); a model without it is still
#: written as :data:`FORMAT`, which older readers take.
FORMAT_STRIBECK = "ffn-identified-model/3"
#: Older formats still read.
_READS = ("ffn-identified-model/1", FORMAT, FORMAT_STRIBECK)
#: The documented servo's entries recorded and compared on load.
_DOCUMENTED = ("kp", "kv", "ktau", "ti", "monitor_scale")
#: Relative difference under which two recorded gains count as the same (JSON keeps 17
#: significant digits; this only absorbs a rewrite by another tool).
_SAME = 1e-9


def save_model(path: str | os.PathLike[str], robot: Robot, estimates: Estimates | ArmModel) -> Path:
    """Write the estimates (or a whole arm model) for ``robot`` to ``path`` (JSON).

    The file is written whole or not at all (:func:`ffn.files.atomic_write`). Returns the
    path.
    """
    arm = estimates if isinstance(estimates, ArmModel) else None
    if arm is not None:
        estimates = arm.estimates
    if not isinstance(estimates, Estimates):
        raise ParameterError(f"save_model needs Estimates or an ArmModel, got {_short(estimates)}")
    g = estimates.gravity
    s = robot.servo
    friction = estimates.friction
    rise = isinstance(friction, StribeckFriction) and friction.has_rise
    doc: dict[str, Any] = {
        "format": FORMAT_STRIBECK if rise else FORMAT,
        "robot": robot.name,
        "joints": robot.joint_names,
        "units": "SI (N m, N m s/rad, s); C(q) is dimensionless",
        "friction": _friction_doc(friction),
        "gravity": {
            "parameters": list(g.regressor.names),
            "assume_zero": list(robot.gravity_assume_zero),
            "a": g.a.tolist(),
            "b": g.b.tolist(),
            "time_constants": None if g.time_constants is None else g.time_constants.tolist(),
        },
        "monitor_scale": s.monitor_scale.tolist(),
        "documentation": {key: getattr(s, key).tolist() for key in _DOCUMENTED},
    }
    if arm is not None:
        doc["servo"] = _servo_doc(arm)
    if arm is not None and arm.dynamics is not None:
        doc["dynamics"] = arm.dynamics.as_doc()  # identified inertias (docs/dynamics.md)
    return atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


def _friction_doc(friction: FrictionModel) -> dict[str, Any]:
    """The friction section: eq. (3)'s D and mu, and the Stribeck rise where there is one."""
    doc: dict[str, Any] = {
        "viscous": friction.viscous.tolist(),
        "coulomb": friction.coulomb.tolist(),
    }
    if isinstance(friction, StribeckFriction) and friction.has_rise:
        doc["static"] = friction.static.tolist()
        doc["stribeck_velocity"] = friction.stribeck_velocity.tolist()
        doc["exponent"] = friction.exponent
        doc["sign_band"] = friction.sign_band
    return doc


def _servo_doc(arm: ArmModel) -> dict[str, Any]:
    s = arm.servo
    return {
        "source": arm.source,
        "kp": s.kp.tolist(),
        "kv": s.kv.tolist(),
        "ktau": s.ktau.tolist(),
        "ti": s.ti.tolist(),
        "controller_period_s": arm.timing.controller_period_s,
        "servo_period_s": arm.timing.servo_period_s,
        "monitor_sampling": arm.timing.monitor_sampling,
        "reference_delay_periods": arm.reference_delay,
        "reference_delay_samples": arm.reference_delay_samples,
        "monitor_delay_periods": arm.monitor_delay,
        "monitor_mix": arm.monitor_mix,
        "monitor_delay_samples": arm.monitor_delay_samples,
        "velocity_filter_s": arm.velocity_filter_s,
        "noise_sigma": None if arm.noise_sigma is None else arm.noise_sigma.tolist(),
    }


def load_model(path: str | os.PathLike[str], robot: Robot) -> ArmModel:
    """Read a whole arm model (estimates and servo) for ``robot``.

    A file without a commissioned servo gives the robot's documented servo and the default
    timing. ConfigurationError for a file of another robot, or a damaged one.
    """
    p = Path(path)
    doc = _read(p)
    estimates = _estimates(doc, p, robot)
    dynamics = _dynamics(doc, p, robot)
    if doc.get("servo") is None:
        return ArmModel(robot.servo, Timing(), estimates, dynamics=dynamics)
    servo = _table(doc, "servo", p)
    n = robot.nq
    try:
        gains = ServoGains.create(
            _numbers(servo, "kp", p, n, "servo"),
            _numbers(servo, "kv", p, n, "servo"),
            _numbers(servo, "ktau", p, n, "servo"),
            _numbers(servo, "ti", p, n, "servo"),
            robot.servo.monitor_scale,
            n,
        )
        timing = Timing(
            _number(servo, "controller_period_s", p, "servo"),
            _number(servo, "servo_period_s", p, "servo"),
            _text(servo, "monitor_sampling", p, "servo"),
        )
    except FfnError as err:
        if isinstance(err, ConfigurationError):
            raise
        raise ConfigurationError(f"{p}: servo: {err}") from err
    noise = None
    if servo.get("noise_sigma") is not None:
        noise = np.asarray(_numbers(servo, "noise_sigma", p, n, "servo"), dtype=float)
    source = servo.get("source", "commissioned")
    if not isinstance(source, str):
        raise ConfigurationError(f"{p}: servo.source must be a string, got {source!r}")
    mon_samples = _samples(servo, p, timing, "monitor_delay_samples")
    if mon_samples and timing.monitor_sampling != "last":
        raise ConfigurationError(
            f"{p}: servo.monitor_delay_samples = {mon_samples} needs monitor_sampling "
            f"'last', got {timing.monitor_sampling!r}"
        )
    return ArmModel(
        gains,
        timing,
        estimates,
        _periods(servo, "reference_delay_periods", p),
        _periods(servo, "monitor_delay_periods", p),
        noise,
        source,
        _mix(servo, p),
        _filter(servo, p),
        dynamics=dynamics,
        reference_delay_samples=_samples(servo, p, timing),
        monitor_delay_samples=mon_samples,
    )


def _dynamics(doc: dict[str, Any], p: Path, robot: Robot) -> IdentifiedDynamics | None:
    """The identified dynamics section (None where a file has none: older files load)."""
    if doc.get("dynamics") is None:
        return None
    found = IdentifiedDynamics.from_doc(doc["dynamics"], robot.model, p)
    return dataclasses.replace(found, home=frozen(robot.home))  # its motions' centre


def _filter(servo: dict[str, Any], p: Path) -> float:
    """The servo section's velocity filter [s] (0 where an older file has none)."""
    tau = servo.get("velocity_filter_s", 0.0)
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not 0.0 <= tau < 1.0:
        raise ConfigurationError(
            f"{p}: servo.velocity_filter_s must be a number of seconds in [0, 1), got {tau!r}"
        )
    return float(tau)


def _samples(
    servo: dict[str, Any], p: Path, timing: Timing, key: str = "reference_delay_samples"
) -> int:
    """The servo section's part-period delay ``key`` [servo samples] (0 in older files)."""
    value = servo.get(key, 0)
    largest = timing.substeps - 1
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= largest:
        raise ConfigurationError(
            f"{p}: servo.{key} must be a whole number in 0..{largest} "
            f"(servo samples in a period), got {_short(value)}"
        )
    return value


def _mix(servo: dict[str, Any], p: Path) -> float:
    """The servo section's monitor mix in [0, 1) (0 where an older file has none)."""
    mix = servo.get("monitor_mix", 0.0)
    if isinstance(mix, bool) or not isinstance(mix, int | float) or not 0.0 <= mix < 1.0:
        raise ConfigurationError(f"{p}: servo.monitor_mix must be a number in [0, 1), got {mix!r}")
    return float(mix)


def load_estimates(path: str | os.PathLike[str], robot: Robot) -> Estimates:
    """Read a model written by :func:`save_model` (or ``ffn identify --out``) for ``robot``.

    ConfigurationError for a file of another robot (name, joints, monitor scale, servo
    documentation), or a damaged one (naming the key).
    """
    p = Path(path)
    return _estimates(_read(p), p, robot)


def _read(p: Path) -> dict[str, Any]:
    """The file's JSON object, its format checked."""
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise ConfigurationError(f"no identified model at {p}") from err
    except UnicodeDecodeError as err:
        raise ConfigurationError(f"{p}: not JSON (not UTF-8 text)") from err
    except OSError as err:
        raise FileError(f"cannot read the model {p}: {err.strerror or err}") from err
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as err:
        raise ConfigurationError(f"{p}: not JSON ({err})") from err
    if not isinstance(doc, dict) or doc.get("format") not in _READS:
        raise ConfigurationError(f"{p}: not an identified model (format must be {FORMAT!r})")
    return doc


def _estimates(doc: dict[str, Any], p: Path, robot: Robot) -> Estimates:
    _check_robot(doc, p, robot)
    n = robot.nq
    reg = robot.gravity_regressor()
    grav = _table(doc, "gravity", p)
    names = grav.get("parameters")
    if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
        raise ConfigurationError(
            f"{p}: gravity.parameters must be a list of names, got {_short(names)}"
        )
    if names != list(reg.names):
        raise ConfigurationError(
            f"{p}: gravity parameters {names} do not match the robot's base regressor "
            f"{list(reg.names)}"
        )
    fr = _table(doc, "friction", p)
    viscous = _numbers(fr, "viscous", p, n, "friction")
    coulomb = _numbers(fr, "coulomb", p, n, "friction")
    a = _numbers(grav, "a", p, None, "gravity")
    b = _numbers(grav, "b", p, None, "gravity")
    tc = (
        None
        if grav.get("time_constants") is None
        else _numbers(grav, "time_constants", p, None, "gravity")
    )
    try:
        friction = _friction(fr, p, n, viscous, coulomb)
        gravity = GravityModel.create(reg, np.asarray(a), np.asarray(b), tc)
    except FfnError as err:
        raise ConfigurationError(f"{p}: {err}") from err
    return Estimates(friction, gravity)


def _friction(
    fr: dict[str, Any], p: Path, n: int, viscous: list[float], coulomb: list[float]
) -> FrictionModel:
    """Eq. (3), or the Stribeck curve where the section has ``static`` (format 3)."""
    if fr.get("static") is None:
        return FrictionModel.create(viscous, coulomb, n)
    return StribeckFriction.create_stribeck(
        viscous,
        coulomb,
        _numbers(fr, "static", p, n, "friction"),
        _numbers(fr, "stribeck_velocity", p, n, "friction"),
        n,
        exponent=_number(fr, "exponent", p, "friction"),
        sign_band=_number(fr, "sign_band", p, "friction"),
    )


def _check_robot(doc: dict[str, Any], p: Path, robot: Robot) -> None:
    """Refuse a model of another arm: joints, name, monitor scale, servo documentation."""
    if doc.get("joints") != robot.joint_names:
        raise ConfigurationError(
            f"{p}: the model is for joints {_short(doc.get('joints'))}, "
            f"robot {robot.name!r} has {robot.joint_names}"
        )
    name = doc.get("robot")
    if name != robot.name:
        raise ConfigurationError(
            f"{p}: the model is for robot {_short(name)}, not {robot.name!r} (identify this "
            f"arm: `ffn identify {robot.name} --out FILE`)"
        )
    n = robot.nq
    recorded = [("monitor_scale", "monitor_scale", _numbers(doc, "monitor_scale", p, n, ""))]
    if doc.get("documentation") is not None:
        documented = _table(doc, "documentation", p)
        for key in _DOCUMENTED:
            values = _numbers(documented, key, p, n, "documentation")
            recorded.append((f"documentation.{key}", key, values))
    for label, key, values in recorded:
        now = getattr(robot.servo, key)
        if not np.allclose(values, now, rtol=_SAME, atol=0.0):
            raise ConfigurationError(
                f"{p}: the model was identified with {label} {values}, robot "
                f"{robot.name!r} documents {now.tolist()}: identify it again"
            )


def _table(doc: dict[str, Any], key: str, p: Path) -> dict[str, Any]:
    if key not in doc:
        raise ConfigurationError(f"{p}: missing key {key!r}")
    value = doc[key]
    if not isinstance(value, dict):
        raise ConfigurationError(
            f"{p}: {key!r} must be a table (a JSON object), got {_short(value)}"
        )
    return value


def _name(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _numbers(table: dict[str, Any], key: str, p: Path, n: int | None, where: str) -> list[float]:
    """``table[key]`` as a list of finite numbers (of length ``n`` if given)."""
    if key not in table:
        raise ConfigurationError(f"{p}: missing key {_name(where, key)!r}")
    value = table[key]
    if not isinstance(value, list) or not all(_is_number(x) for x in value):
        raise ConfigurationError(
            f"{p}: {_name(where, key)} must be a list of numbers, got {_short(value)}"
        )
    if n is not None and len(value) != n:
        raise ConfigurationError(
            f"{p}: {_name(where, key)} must have {n} values (one per joint), got {len(value)}"
        )
    out = [_float(x) for x in value]
    if not all(math.isfinite(x) for x in out):
        raise ConfigurationError(f"{p}: {_name(where, key)} must be finite, got {_short(value)}")
    return out


def _number(table: dict[str, Any], key: str, p: Path, where: str) -> float:
    if key not in table:
        raise ConfigurationError(f"{p}: missing key {_name(where, key)!r}")
    value = table[key]
    if not _is_number(value):
        raise ConfigurationError(f"{p}: {_name(where, key)} must be a number, got {_short(value)}")
    x = _float(value)
    if not math.isfinite(x):
        raise ConfigurationError(f"{p}: {_name(where, key)} must be finite, got {_short(value)}")
    return x


def _text(table: dict[str, Any], key: str, p: Path, where: str) -> str:
    if key not in table:
        raise ConfigurationError(f"{p}: missing key {_name(where, key)!r}")
    value = table[key]
    if not isinstance(value, str):
        raise ConfigurationError(f"{p}: {_name(where, key)} must be a string, got {_short(value)}")
    return value


def _periods(table: dict[str, Any], key: str, p: Path) -> int:
    if key not in table:
        raise ConfigurationError(f"{p}: missing key 'servo.{key}'")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_DELAY_PERIODS:
        raise ConfigurationError(
            f"{p}: servo.{key} must be a whole number in 0..{MAX_DELAY_PERIODS}, "
            f"got {_short(value)}"
        )
    return value


def _float(x: float) -> float:
    try:
        return float(x)
    except OverflowError:  # a JSON integer beyond any float
        return math.inf


def _is_number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _short(value: object) -> str:
    text = " ".join(repr(value).split())  # one line
    return text if len(text) <= 80 else text[:77] + "..."
