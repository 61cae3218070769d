"""Robots: load a URDF arm with the defaults that a simulation and the controller need.

A spec is a name in the project's registry (``robots/<name>/robot.toml``), an
example-robot-data name, or a path to a URDF file. Registry entries carry every number with
its source; the other two get generic defaults, documented in :func:`generic_defaults`.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ffn._validate import frozen, vector
from ffn.errors import ConfigurationError, ParameterError, RobotNotFoundError
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityRegressor
from ffn.models.servo import ServoGains, integral_time_for_time_constant, slow_time_constant

__all__ = ["Robot", "load_robot", "registry_names", "registry_path"]

#: Generic servo defaults for arms outside the registry: the MK3S's gains (section 3.1).
GENERIC_KP = 25.0
GENERIC_KV = 150.0
#: Generic gravity transient time constant [s]: of the order of the MK3S's (section 3.2).
GENERIC_TIME_CONSTANT_S = 0.5


@dataclass(frozen=True, eq=False)
class Robot:
    """An arm: its Pinocchio model and the defaults a simulation and controller start from.

    Attributes:
        name: registry name, example-robot-data name or URDF stem.
        model: the Pinocchio model of the arm joints (locked joints removed, armature set).
        tip_frame: name of the frame where the tip force acts by default.
        home: home posture [rad].
        servo: the servo's gains (what the controller may know).
        friction: the true friction of the simulated arm [N·m, N·m·s/rad].
        offset: the true constant torque offset b of eq. (10) [N·m].
        gravity_time_constants: the true slow time constant T of eq. (11) per joint [s]: the
            slowest root of the joint's linear closed loop (servo, nominal inertia, friction
            at rest), as the simulated arm has it.
        description: one line for people.
        visual_model: Pinocchio visual geometry, when the URDF has one.
        urdf_path: the URDF file the model was built from.
        demo_push_n: peak of the demo's tip push [N] (section 3.3 uses about 100 N).
        gravity_assume_zero: base gravity parameters that the arm's design makes zero
            (left out of C(q); see :class:`ffn.models.GravityRegressor`).
        floor_z_m: the floor's height in the base frame [m] (0: the arm stands on it); None
            when no floor is within the arm's reach (an arm on a humanoid's shoulder). The
            dynamic identification's motions keep clear of it.

    """

    name: str
    model: pin.Model
    tip_frame: str
    home: np.ndarray
    servo: ServoGains
    friction: FrictionModel
    offset: np.ndarray
    gravity_time_constants: np.ndarray
    description: str = ""
    visual_model: pin.GeometryModel | None = None
    urdf_path: Path | None = None
    demo_push_n: float = 100.0
    gravity_assume_zero: tuple[str, ...] = ()
    floor_z_m: float | None = 0.0

    def gravity_regressor(self) -> GravityRegressor:
        """The base gravity regressor C(q) of eq. (10), from the kinematics only."""
        return GravityRegressor.from_model(self.model, assume_zero=self.gravity_assume_zero)

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.model.nq)

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints, in configuration order."""
        return [str(n) for n in list(self.model.names)[1:]]

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio index of the tip frame."""
        return int(self.model.getFrameId(self.tip_frame))

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits [rad]."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits [rad]."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    def frame_position(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World position of ``frame`` (the tip by default) at posture ``q`` [m]."""
        data = self.model.createData()
        fid = self.tip_frame_id if frame is None else self.frame_id(frame)
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return np.array(data.oMf[fid].translation)

    def frame_path(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World positions of ``frame`` (the tip by default) along postures ``q`` (N, n) [m].

        Returns an (N, 3) array.
        """
        data = self.model.createData()
        fid = self.tip_frame_id if frame is None else self.frame_id(frame)
        out = np.empty((q.shape[0], 3))
        for k in range(q.shape[0]):
            pin.framesForwardKinematics(self.model, data, q[k])
            out[k] = data.oMf[fid].translation
        return out

    def frame_id(self, frame: str) -> int:
        """Pinocchio index of ``frame``, or ParameterError naming the known frames."""
        if not self.model.existFrame(frame):
            names = ", ".join(f.name for f in self.model.frames)
            raise ParameterError(f"unknown frame {frame!r} on robot {self.name!r}; known: {names}")
        return int(self.model.getFrameId(frame))


def registry_path() -> Path:
    """The folder that holds the robot registry.

    ``FFN_ROBOTS_PATH`` wins; then the copy shipped inside the installed package; then the
    repository's ``robots/`` beside ``src/`` (an editable install).
    """
    env = os.environ.get("FFN_ROBOTS_PATH")
    if env:
        return Path(env)
    shipped = Path(str(resources.files("ffn"))) / "_robots"
    if shipped.is_dir():
        return shipped
    return Path(__file__).resolve().parents[2] / "robots"


def registry_names() -> list[str]:
    """Sorted names of the registry robots."""
    root = registry_path()
    return sorted(p.parent.name for p in root.glob("*/robot.toml"))


def load_robot(spec: str | os.PathLike[str]) -> Robot:
    """Load a robot by registry name, example-robot-data name, or URDF path.

    Raises:
        RobotNotFoundError: the spec matches none of the three, with the known names.

    """
    text = os.fspath(spec) if isinstance(spec, str | os.PathLike) else None
    if not isinstance(text, str) or not text:
        raise RobotNotFoundError(
            f"a robot spec is a registry name, an example-robot-data name or a URDF path, "
            f"got {spec!r}; registry: {', '.join(registry_names())}"
        )
    entry = registry_path() / text / "robot.toml"
    if _is_file(entry):
        return _load_registry(entry)
    path = Path(text)
    if path.suffix.lower() == ".urdf":
        if not _is_file(path):
            raise RobotNotFoundError(f"URDF file not found: {path}")
        model, visual = _build_from_urdf(path)
        return _generic(path.stem, model, visual, path)
    erd_names = _erd_names()
    if text in erd_names:
        model, visual, urdf = _build_from_erd(text, [])
        return _generic(text, model, visual, urdf)
    known = ", ".join(registry_names())
    raise RobotNotFoundError(
        f"unknown robot {text!r}; registry: {known}; or an example-robot-data name "
        f"(for example {', '.join(sorted(erd_names)[:6])}, ...), or a path to a .urdf file"
    )


# -- internals ---------------------------------------------------------------------------


def _is_file(path: Path) -> bool:
    """Whether ``path`` is a file; False for a name the file system refuses (too long, ...)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


@cache
def _erd_names() -> frozenset[str]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency of the package
        return frozenset()
    return frozenset(ROBOTS)


def _build_from_urdf(path: Path) -> tuple[pin.Model, pin.GeometryModel | None]:
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as err:
        raise ConfigurationError(f"cannot read URDF {path}: {err}") from err
    visual: pin.GeometryModel | None
    try:
        visual = pin.buildGeomFromUrdf(
            model, str(path), pin.GeometryType.VISUAL, package_dirs=[str(path.parent)]
        )
    except (RuntimeError, ValueError):
        visual = None
    return model, visual


def _build_from_erd(
    name: str, locked: list[str]
) -> tuple[pin.Model, pin.GeometryModel | None, Path | None]:
    import example_robot_data as erd

    wrapper = erd.load(name)
    model, visual = wrapper.model, wrapper.visual_model
    urdf = getattr(wrapper, "urdf", None)
    if locked:
        model, visual = _lock(model, visual, locked, name)
    return model, visual, Path(urdf) if isinstance(urdf, str) else None


def _lock(
    model: pin.Model, visual: pin.GeometryModel | None, locked: list[str], name: str
) -> tuple[pin.Model, pin.GeometryModel | None]:
    ids = []
    for joint in locked:
        if not model.existJointName(joint):
            raise ConfigurationError(
                f"robot {name!r}: locked joint {joint!r} not in the model; "
                f"joints: {', '.join(list(model.names)[1:])}"
            )
        ids.append(model.getJointId(joint))
    q_ref = pin.neutral(model)
    if visual is None:
        return pin.buildReducedModel(model, ids, q_ref), None
    reduced, geoms = pin.buildReducedModel(model, [visual], ids, q_ref)
    return reduced, geoms[0]


def _check_arm(model: pin.Model, name: str) -> None:
    if model.nq != model.nv or model.nq == 0:
        raise ConfigurationError(
            f"robot {name!r}: ffn supports fixed-base arms whose joints have one coordinate "
            f"each (nq == nv > 0), got nq={model.nq}, nv={model.nv}"
        )


def _nominal_inertia(model: pin.Model, q: np.ndarray) -> np.ndarray:
    data = model.createData()
    return np.array(np.diag(pin.crba(model, data, q)), dtype=float)


def _generic(
    name: str, model: pin.Model, visual: pin.GeometryModel | None, urdf: Path | None
) -> Robot:
    """A robot outside the registry, with the generic defaults (MK3S-style gains)."""
    _check_arm(model, name)
    n = model.nq
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    home = np.clip(pin.neutral(model), lower, upper)
    tip = model.frames[len(model.frames) - 1].name
    time_constants = np.full(n, GENERIC_TIME_CONSTANT_S)
    kp, kv = np.full(n, GENERIC_KP), np.full(n, GENERIC_KV)
    servo = ServoGains.create(
        kp,
        kv,
        _nominal_inertia(model, home),
        integral_time_for_time_constant(kp, kv, time_constants),
        np.ones(n),
        n,
    )
    return Robot(
        name=name,
        model=model,
        tip_frame=tip,
        home=frozen(home),
        servo=servo,
        friction=FrictionModel.zero(n),
        offset=frozen(np.zeros(n)),
        gravity_time_constants=frozen(time_constants),
        description=(
            f"{name} with generic defaults (not in the registry): MK3S gains (section 3.1), "
            "Ktau = diag H(home), no friction, T = 0.5 s (chosen)"
        ),
        visual_model=visual,
        urdf_path=urdf,
    )


def _table(doc: dict[str, Any], key: str, path: Path) -> dict[str, Any]:
    value = doc.get(key)
    if not isinstance(value, dict):
        raise ConfigurationError(f"{path}: missing table [{key}]")
    return value


def _units_scale(table: dict[str, Any], monitor: np.ndarray, path: Path, key: str) -> np.ndarray:
    units = table.get("units", "si")
    if units == "monitor":
        return monitor
    if units == "si":
        return np.ones_like(monitor)
    raise ConfigurationError(f"{path}: [{key}] units must be 'si' or 'monitor', got {units!r}")


def _load_registry(path: Path) -> Robot:
    doc = tomllib.loads(path.read_text())
    name = str(doc.get("name", path.parent.name))
    mdl = _table(doc, "model", path)
    locked = list(mdl.get("locked_joints", []))
    urdf_path: Path | None
    if "urdf" in mdl:
        urdf_path = path.parent / str(mdl["urdf"])
        model, visual = _build_from_urdf(urdf_path)
        if locked:
            model, visual = _lock(model, visual, locked, name)
    elif "example_robot_data" in mdl:
        model, visual, urdf_path = _build_from_erd(str(mdl["example_robot_data"]), locked)
    else:
        raise ConfigurationError(f"{path}: [model] needs 'urdf' or 'example_robot_data'")
    _check_arm(model, name)
    n = model.nq
    try:
        home = vector("home", mdl["home"], n)
        if "armature" in mdl:
            model.armature = np.array(vector("armature", mdl["armature"], n, nonnegative=True))
        monitor = vector("monitor scale", _table(doc, "monitor", path)["scale"], n, positive=True)
        srv = _table(doc, "servo", path)
        srv_scale = _units_scale(srv, monitor, path, "servo")
        kp = vector("Kp", srv["kp"], n, positive=True)
        kv = vector("Kv", srv["kv"], n, positive=True)
        time_constants = vector("time_constants", srv["time_constants"], n, positive=True)
        if srv["ktau"] == "home":
            ktau = _nominal_inertia(model, home)
        else:
            ktau = vector("Ktau", srv["ktau"], n, positive=True) * srv_scale
        tru = _table(doc, "truth", path)
        tru_scale = _units_scale(tru, monitor, path, "truth")
        friction = FrictionModel.create(
            vector("viscous", tru["viscous"], n, nonnegative=True) * tru_scale,
            vector("coulomb", tru["coulomb"], n, nonnegative=True) * tru_scale,
            n,
        )
        ti, time_constants = _integral_times(kp, kv, ktau, time_constants, friction)
        servo = ServoGains.create(kp, kv, ktau, ti, monitor, n)
        offset = vector("offset", tru.get("offset", np.zeros(n)), n) * tru_scale
    except KeyError as err:
        raise ConfigurationError(f"{path}: missing key {err}") from err
    except ParameterError as err:
        raise ConfigurationError(f"{path}: {err}") from err
    tip = str(mdl.get("tip_frame", model.frames[len(model.frames) - 1].name))
    if not model.existFrame(tip):
        raise ConfigurationError(f"{path}: tip frame {tip!r} not in the model")
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    if np.any(home < lower) or np.any(home > upper):
        raise ConfigurationError(f"{path}: home {home.tolist()} outside the joint limits")
    return Robot(
        name=name,
        model=model,
        tip_frame=tip,
        home=frozen(np.array(home)),
        servo=servo,
        friction=friction,
        offset=frozen(np.array(offset)),
        gravity_time_constants=time_constants,
        description=str(doc.get("description", "")),
        visual_model=visual,
        urdf_path=urdf_path,
        demo_push_n=float(doc.get("demo", {}).get("push_peak_n", 100.0)),
        gravity_assume_zero=_assume_zero(doc, path),
        floor_z_m=_floor(mdl, path),
    )


def _integral_times(
    kp: np.ndarray, kv: np.ndarray, ktau: np.ndarray, wanted: np.ndarray, friction: FrictionModel
) -> tuple[np.ndarray, np.ndarray]:
    """Integral times Ti and the true slow time constants T they give, per joint.

    Ti is chosen so that the joint's linear closed loop, its friction at rest included, has
    the wanted T (the servo is tuned on the arm it drives). Where friction alone makes the
    loop slower than the wanted T (a light joint whose smoothed Coulomb term dominates), no
    Ti can; that joint keeps the Ti of the friction-free loop, and its true T is what the
    loop with friction then has.
    """
    damping = friction.slope_at_rest / ktau
    ti = np.empty_like(wanted)
    for j in range(wanted.shape[0]):
        try:
            ti[j] = integral_time_for_time_constant(kp[j], kv[j], wanted[j], damping[j])
        except ParameterError:
            ti[j] = integral_time_for_time_constant(kp[j], kv[j], wanted[j])
    return ti, frozen(slow_time_constant(kp, kv, ti, damping))


def _floor(mdl: dict[str, Any], path: Path) -> float | None:
    """``[model] floor_z_m``: a height [m], or "none" (no floor within reach); default 0."""
    value = mdl.get("floor_z_m", 0.0)
    if value == "none":
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(
            f'{path}: [model] floor_z_m = {value!r}: a finite height [m] or "none" '
            "(no floor within the arm's reach)"
        )
    return float(value)


def _assume_zero(doc: dict[str, Any], path: Path) -> tuple[str, ...]:
    value = doc.get("gravity", {}).get("assume_zero", [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigurationError(f"{path}: [gravity] assume_zero must be a list of names")
    return tuple(value)
