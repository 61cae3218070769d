"""A suite run on a truth profile other than ``matched``: commission, then run.

On ``matched`` the simulated servo is the law's own model and a run needs nothing measured.
On a realistic profile (``typical``, ``harsh``, a ``random`` draw: ffn.sim.profiles) a law that
predicts the servo runs on what commissioning measured on that arm (ffn.ident.commission:
gains, delays, monitor sampling and mix, velocity filter, noise), as it would on a real one;
the estimates are the profile's own friction and gravity as its monitor reports them
(:func:`ffn.sim.profiles.profile_estimates`: what a perfect identification would find; the
robot file's on ``matched``), or with ``--estimates identified`` commissioning and section
2.4 together on the profile's arm (ffn.ident.identify, as on a real arm). A model-free law
asked for cf < 1 also gets the arm's inertia identified through the same interface
(:func:`ffn.ident.identify_dynamics`, as ``ffn identify --dynamics`` does on a real arm),
which bounds its force gain (ffn.control.inertia_bound); the row's ``cf_realised`` is the
law's. The run
starts with :data:`PREROLL_S` of position mode while the law watches (how a cell enters
forcefree mode, docs/robustness.md), and eq. (6) is integrated with the profile's true
friction.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace
from functools import cache

from ffn.bench.records import Task
from ffn.bench.suite import robot_model
from ffn.control import from_identification, law_class
from ffn.control.law import Law
from ffn.errors import FfnError, FfnWarning
from ffn.ident import Commissioning, commission, identify, identify_dynamics
from ffn.records import ArmModel, Trajectory
from ffn.robot import Robot
from ffn.runtime import RestHold
from ffn.sim import ForceSource, run_ideal, simulated_law
from ffn.sim.forces import Shifted
from ffn.sim.profiles import (
    TruthProfile,
    build_arm,
    profile,
    profile_estimates,
    truth_friction,
)
from ffn.sim.run import run_on_arm

__all__ = ["PREROLL_S", "PROFILE_MODEL", "commissioned_model", "run_law_on", "run_on_profile"]

#: A task's model path that says "identify on the profile's arm where it runs".
PROFILE_MODEL = "identified on the profile's arm"

#: The start of a law's warning that it realises a larger cf than asked (ffn.control.law).
_REALISES = r"law '[^']*': cf = \S+ is below the lowest cf it realises"

#: Position mode before forcefree on a realistic profile [s]. Chosen: 0.5 s, 500 readings at
#: 1 ms for the law's estimate of the servo's integrator to average the monitor's noise.
PREROLL_S = 0.5


@cache
def _profile(name: str, seed: int | None) -> TruthProfile:
    return profile(name, seed)


def commissioned_model(robot: Robot, prof: TruthProfile) -> ArmModel:
    """What commissioning measures on an arm of ``prof``, with the profile's own estimates.

    The servo, delays, monitor sampling and noise as :func:`ffn.ident.commission` finds them
    on ``robot`` built with ``prof``; the friction and gravity as a perfect identification
    would find them there (:func:`~ffn.sim.profiles.profile_estimates`).
    """
    c = commission(robot, build_arm(robot, prof))
    return c.arm_model(profile_estimates(robot, prof))


@cache
def _commissioning(robot_name: str, name: str, seed: int | None) -> Commissioning:
    """Commissioning on the named profile's arm (cached per worker process)."""
    robot = robot_model(robot_name)
    return commission(robot, build_arm(robot, _profile(name, seed)))


@cache
def _commissioned(robot_name: str, name: str, seed: int | None) -> ArmModel:
    """:func:`commissioned_model` on the named profile's arm (cached per worker process)."""
    robot = robot_model(robot_name)
    prof = _profile(name, seed)
    return _commissioning(robot_name, name, seed).arm_model(profile_estimates(robot, prof))


@cache
def _with_inertia(robot_name: str, name: str, seed: int | None, identified: bool) -> ArmModel:
    """The arm's model with its inertia identified on the profile's arm (cached per worker).

    :func:`ffn.ident.identify_dynamics` through the arm's interface, on the commissioning
    already measured, fitting friction and gravity jointly with the inertia (its default):
    the dynamics that ``ffn identify --dynamics`` writes. Only the identified H is used,
    to bound a model-free law's force gain; the estimates stay the model's. Where the
    identification cannot be made on the arm (an :class:`~ffn.errors.FfnError`), a warning
    says why and the model is the commissioning's alone.
    """
    robot = robot_model(robot_name)
    model = (
        _identified(robot_name, name, seed) if identified else _commissioned(robot_name, name, seed)
    )
    arm = build_arm(robot, _profile(name, seed))
    try:
        found = identify_dynamics(robot, arm, commissioning=_commissioning(robot_name, name, seed))
    except FfnError as err:  # as on a real arm: the law is then built on commissioning alone
        warnings.warn(
            f"{robot_name}: inertia not identified ({err}); the law's constant bound stands",
            FfnWarning,
            stacklevel=2,
        )
        return model
    return replace(model, dynamics=found.arm_model(robot).dynamics)


@cache
def _identified(robot_name: str, name: str, seed: int | None) -> ArmModel:
    """Commissioning and section 2.4 on the profile's arm (cached per worker process)."""
    robot = robot_model(robot_name)
    return identify(robot, build_arm(robot, _profile(name, seed))).arm_model()


def _law(task: Task, identified: bool) -> Law:
    """The task's law: from what was measured on the arm for a model-free law.

    At cf < 1 a model-free law's arm model carries the identified inertia (:func:`_with_inertia`).
    """
    robot = robot_model(task.robot.name)
    name, seed = task.servo_profile, task.draw_seed
    free = law_class(task.law).needs == "documentation"
    if free and task.cf < 1.0:
        model = _with_inertia(task.robot.name, name, seed, identified)
    elif identified:
        model = _identified(task.robot.name, name, seed)
    else:
        model = _commissioned(task.robot.name, name, seed)
    if not free:
        return simulated_law(
            robot, cf=task.cf, cd=task.cd, cg=task.cg, law=task.law, estimates=model.estimates
        )
    with warnings.catch_warnings():
        # each draw's bound differs, so its warning would repeat per draw: the row's
        # cf_realised and the profile table's column say it instead
        warnings.filterwarnings("ignore", _REALISES, FfnWarning)
        return from_identification(model, cf=task.cf, cd=task.cd, cg=task.cg, law=task.law)


def run_on_profile(
    task: Task, force: ForceSource | None, identified: bool
) -> tuple[Trajectory, Trajectory, tuple[float, float], float, Trajectory | None]:
    """The run, its eq. (6) twin, (wall, CPU) time [s], cf_realised, eq. (6) at cf_realised.

    The last is None where cf_realised is cf or the run tripped. ``identified``: identify
    the profile's arm (else commission it and take the profile's own friction and gravity).
    cf_realised is the law's, as built from what was measured.
    """
    prof = _profile(task.servo_profile, task.draw_seed)
    law = _law(task, identified)
    if task.rest_hold:
        law = RestHold(law, robot_model(task.robot.name))
    real, ideal, clocks = run_law_on(task, force, prof, law)
    at_realised = None
    if law.cf_realised != task.cf and real.stable:
        robot = robot_model(task.robot.name)
        at_realised = run_ideal(
            robot,
            cf=law.cf_realised,
            cd=task.cd,
            cg=task.cg,
            duration_s=task.scenario.duration_s,
            force=force,
            friction=truth_friction(robot, prof),
        )
    return real, ideal, clocks, law.cf_realised, at_realised


def run_law_on(
    task: Task, force: ForceSource | None, prof: TruthProfile, law: Law
) -> tuple[Trajectory, Trajectory, tuple[float, float]]:
    """``law`` on an arm of ``prof`` under the task's force, and its eq. (6) twin.

    The task's robot, coefficients and duration, after :data:`PREROLL_S` of position mode;
    eq. (6) with ``prof``'s true friction. Returns the realised run, the ideal one and the
    run's (wall, CPU) time [s]. Any profile, a named one or a variant of it
    (benchmarks/row_effects.py reverts one effect at a time).
    """
    robot = robot_model(task.robot.name)
    shifted = None if force is None else Shifted(force, PREROLL_S)
    arm = build_arm(robot, prof, force=shifted)
    duration = task.scenario.duration_s
    t0, c0 = time.perf_counter(), time.process_time()
    real = run_on_arm(arm, law, duration, preroll_s=PREROLL_S)
    clocks = (time.perf_counter() - t0, time.process_time() - c0)
    ideal = run_ideal(
        robot,
        cf=task.cf,
        cd=task.cd,
        cg=task.cg,
        duration_s=duration,
        force=force,
        friction=truth_friction(robot, prof),
    )
    return real, ideal, clocks
