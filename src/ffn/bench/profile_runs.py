"""A suite run on a truth profile other than ``matched``: commission, then run.

On ``matched`` the simulated servo is the law's own model and a run needs nothing measured.
On a realistic profile (``typical``, ``harsh``, a ``random`` draw: ffn.sim.profiles) a law that
predicts the servo runs on what commissioning measured on that arm (ffn.ident.commission:
gains, delays, monitor sampling and mix, velocity filter, noise), as it would on a real one;
the estimates are the profile's own friction and gravity as its monitor reports them
(:func:`ffn.sim.profiles.profile_estimates`: what a perfect identification would find; the
robot file's on ``matched``), or with ``--estimates identified`` commissioning and section
2.4 together on the profile's arm (ffn.ident.identify, as on a real arm). The run
starts with :data:`PREROLL_S` of position mode while the law watches (how a cell enters
forcefree mode, docs/robustness.md), and eq. (6) is integrated with the profile's true
friction.
"""

from __future__ import annotations

import time
from functools import cache

from ffn.bench.records import Task
from ffn.bench.suite import robot_model
from ffn.control import from_identification, law_class
from ffn.control.law import Law
from ffn.ident import commission, identify
from ffn.records import ArmModel, Trajectory
from ffn.robot import Robot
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
def _commissioned(robot_name: str, name: str, seed: int | None) -> ArmModel:
    """:func:`commissioned_model` on the named profile's arm (cached per worker process)."""
    return commissioned_model(robot_model(robot_name), _profile(name, seed))


@cache
def _identified(robot_name: str, name: str, seed: int | None) -> ArmModel:
    """Commissioning and section 2.4 on the profile's arm (cached per worker process)."""
    robot = robot_model(robot_name)
    return identify(robot, build_arm(robot, _profile(name, seed))).arm_model()


def _law(task: Task, identified: bool) -> Law:
    """The task's law: from what was measured on the arm for a model-free law."""
    robot = robot_model(task.robot.name)
    name, seed = task.servo_profile, task.draw_seed
    model = (
        _identified(task.robot.name, name, seed)
        if identified
        else _commissioned(task.robot.name, name, seed)
    )
    if law_class(task.law).needs != "documentation":
        return simulated_law(
            robot, cf=task.cf, cd=task.cd, cg=task.cg, law=task.law, estimates=model.estimates
        )
    return from_identification(model, cf=task.cf, cd=task.cd, cg=task.cg, law=task.law)


def run_on_profile(
    task: Task, force: ForceSource | None, identified: bool
) -> tuple[Trajectory, Trajectory, tuple[float, float]]:
    """The realised run, its eq. (6) twin and the run's (wall, CPU) time [s].

    ``identified``: identify the profile's arm (else commission it and take the robot
    file's friction and gravity).
    """
    prof = _profile(task.servo_profile, task.draw_seed)
    return run_law_on(task, force, prof, _law(task, identified))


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
