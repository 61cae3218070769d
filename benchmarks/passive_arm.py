"""The arm left to itself against eq. (6): what elastic gears do to the cd > 0 reference.

The bench's eq. (6) arm is rigid with the friction at the joint. On ``typical`` the truth's
gears are two-mass joints with the friction on the motor side (ffn.sim.elastic). This runs
a push scenario on four truth variants (elastic or rigid gears, LuGre or eq. (3)'s tanh
friction) two ways:

- **passive**: the truth's own backend stepped at the servo period with the motors applying
  exactly the gravity torque, no servo and no law: the arm as it is, which eq. (6) at
  (1, 1, 0) describes;
- **law**: the default law commissioned on the variant's arm (as ``ffn bench`` runs it) at
  cf = 1, cg = 0 and each cd of ``--cds``.

Each prints, per joint that eq. (6) moves (the joints nrmse counts, ffn.metrics'
STILL_JOINT_FRACTION of the largest travel), the final travel over eq. (6)'s, integrated
with the variant's true friction: 1 is eq. (6)'s end point.

    python benchmarks/passive_arm.py --robots ur5 kr6r900
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np

from ffn.bench.plan import plan
from ffn.bench.profile_runs import commissioned_model, run_law_on
from ffn.bench.suite import robot_model
from ffn.control import from_identification
from ffn.metrics import STILL_JOINT_FRACTION
from ffn.sim import run_ideal
from ffn.sim.profiles import build_arm, profile, truth_friction

#: The truth variants: name -> fields set on ``typical``.
VARIANTS: dict[str, dict[str, object]] = {
    "elastic, LuGre": {},
    "rigid, LuGre": {"gear_elasticity": False},
    "elastic, tanh": {"friction": "tanh"},
    "rigid, tanh": {"friction": "tanh", "gear_elasticity": False},
}


def passive_travel(robot_name: str, scenario: str, fields: dict[str, object]) -> np.ndarray:
    """Final minus first joint position [rad] of the arm with only its gravity torque."""
    robot = robot_model(robot_name)
    (task, *_) = plan(
        robots=[robot_name], laws=["faithful"], scenarios=[scenario], servo_profile="typical"
    )
    spec = task.scenario.force
    if spec is None:
        raise SystemExit(f"scenario {scenario!r} has no force")
    force = spec.build(robot, task.robot)
    if force.uses_state:
        raise SystemExit(f"scenario {scenario!r}: a force that reads the arm's state")
    prof = dataclasses.replace(profile("typical"), name="passive", **fields)
    arm = build_arm(robot, prof)
    arm.reset(robot.home)
    backend, dt = arm.backend, arm.servo_period_s
    frame = force.frame or robot.tip_frame
    q0, zero3 = backend.q.copy(), np.zeros(3)
    for i in range(round(task.scenario.duration_s / dt)):
        f = force.force(i * dt, zero3, zero3)
        tau_ext = backend.external_torque(f, frame) if np.any(f) else None
        backend.step(backend.gravity(backend.q), tau_ext, dt)
    return np.asarray(backend.q - q0)


def ideal_travel(
    robot_name: str, scenario: str, fields: dict[str, object], cd: float
) -> np.ndarray:
    """Eq. (6)'s final travel [rad] at (1, cd, 0) with the variant's true friction."""
    robot = robot_model(robot_name)
    (task, *_) = plan(
        robots=[robot_name], laws=["faithful"], scenarios=[scenario], servo_profile="typical"
    )
    assert task.scenario.force is not None
    force = task.scenario.force.build(robot, task.robot)
    prof = dataclasses.replace(profile("typical"), name="passive", **fields)
    ideal = run_ideal(
        robot,
        cf=1.0,
        cd=cd,
        cg=0.0,
        duration_s=task.scenario.duration_s,
        force=force,
        friction=truth_friction(robot, prof),
    )
    return np.asarray(ideal.q[-1] - ideal.q[0])


def law_travel(
    robot_name: str, scenario: str, fields: dict[str, object], cd: float
) -> np.ndarray | None:
    """The default law's final travel [rad] at (1, cd, 0), commissioned on the variant."""
    robot = robot_model(robot_name)
    (task, *_) = plan(
        robots=[robot_name], laws=["faithful"], scenarios=[scenario], servo_profile="typical"
    )
    task = dataclasses.replace(task, cf=1.0, cd=cd, cg=0.0)
    assert task.scenario.force is not None
    force = task.scenario.force.build(robot, task.robot)
    prof = dataclasses.replace(profile("typical"), name="passive", **fields)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the commissioning's notes on what it could not tell
        law = from_identification(commissioned_model(robot, prof), cf=1.0, cd=cd, cg=0.0)
        real, _, _ = run_law_on(task, force, prof, law)
    if not real.stable:
        return None
    return np.asarray(real.q[-1] - real.q[0])


def _ratios(travel: np.ndarray | None, ideal: np.ndarray) -> str:
    if travel is None:
        return "trips"
    shown = np.flatnonzero(np.abs(ideal) >= STILL_JOINT_FRACTION * np.abs(ideal).max())
    return ", ".join(f"j{j + 1} {travel[j] / ideal[j]:.3f}" for j in shown)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["ur5"])
    parser.add_argument("--scenario", default="tip-push")
    parser.add_argument("--cds", nargs="+", type=float, default=[0.0, 0.5, 1.0])
    args = parser.parse_args(argv)
    for name in args.robots:
        for variant, fields in VARIANTS.items():
            at_one = ideal_travel(name, args.scenario, fields, 1.0)
            passive = passive_travel(name, args.scenario, fields)
            print(f"{name}, {variant}: passive {_ratios(passive, at_one)}")
            for cd in args.cds:
                ideal = ideal_travel(name, args.scenario, fields, cd)
                travel = law_travel(name, args.scenario, fields, cd)
                print(f"    law at cd = {cd:g}: {_ratios(travel, ideal)}", flush=True)


if __name__ == "__main__":
    main()
