"""The model-free law at cf < 1 with its force gain bounded by the identified inertia.

On each ``random`` draw of a robot: commission the arm as ``ffn bench --servo-profile random``
does (the profile's own friction and gravity as estimates), identify its inertia through the
same interface (:func:`ffn.ident.identify_dynamics`, docs/dynamics.md), and run the tip push
at (cf, 0, 0) twice with the default law built by ``from_identification``: on the
commissioning alone (the constant bound, MAX_MODEL_FREE_FORCE_GAIN) and with the identified
dynamics in the arm model (ffn.control.inertia_bound). Prints, per draw, the largest
lambda(Ktau H^-1) within 0.5 rad of home, true (the truth's H in the monitor's units) and
identified, the bound and the two runs' nrmse against eq. (6) at the cf asked for.

    python benchmarks/identified_bound.py --robot kr6r900 --draws 12 --json PATH
    python benchmarks/identified_bound.py --robot kr6r900 --seeds 14 53 82 83 85
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from ffn.bench.plan import plan
from ffn.bench.profile_runs import commissioned_model, run_law_on
from ffn.bench.suite import robot_model
from ffn.control import from_identification
from ffn.control.inertia_bound import largest_inertia_ratio
from ffn.ident import identify_dynamics
from ffn.ident.dynamics_params import IdentifiedDynamics
from ffn.metrics import nrmse
from ffn.sim.profiles import build_arm, profile
from ffn.sim.truth import dynamic_parameters


def one(item: tuple[str, int, float]) -> dict[str, Any]:
    """One draw: the two runs and the ratios."""
    robot_name, seed, cf = item
    warnings.simplefilter("ignore")  # commissioning's notes, cf below the bound
    start = time.perf_counter()
    robot = robot_model(robot_name)
    prof = profile("random", seed)
    tasks = plan(
        robots=[robot_name],
        laws=["faithful"],
        scenarios=["tip-push"],
        servo_profile="random",
        draws=1,
        seed=seed,
    )
    (task,) = [t for t in tasks if t.cd == 0.0 and t.cf == 0.5]
    task = dataclasses.replace(task, cf=cf)
    force = task.scenario.force.build(robot, task.robot)
    model = commissioned_model(robot, prof)
    dynamics = identify_dynamics(robot, build_arm(robot, prof)).arm_model(robot).dynamics
    scale = 1.0 / (1.0 + prof.ktau_error)  # a true torque as the monitor reports it
    params = np.concatenate([dynamic_parameters(robot), robot.model.armature]) * scale
    truth = IdentifiedDynamics.create(robot.model, params, (), [], [], []).model
    row: dict[str, Any] = {"robot": robot_name, "seed": seed, "cf": cf}
    row["ratio_true"] = largest_inertia_ratio(truth, robot.servo.ktau, robot.home)
    row["ratio_identified"] = largest_inertia_ratio(dynamics.model, robot.servo.ktau, robot.home)
    for name, arm in (
        ("constant", model),
        ("identified", dataclasses.replace(model, dynamics=dynamics)),
    ):
        law = from_identification(arm, cf=cf, cd=0.0, cg=0.0)
        real, ideal, _ = run_law_on(task, force, prof, law)
        row[f"{name}_gain"] = law.max_force_gain
        row[f"{name}_stable"] = bool(real.stable)
        row[f"{name}_nrmse"] = float(nrmse(real, ideal)) if real.stable else None
    row["wall_s"] = time.perf_counter() - start
    return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kr6r900")
    parser.add_argument("--draws", type=int, default=12, help="random draws 0..N-1")
    parser.add_argument("--seeds", type=int, nargs="+", help="these draws instead of 0..N-1")
    parser.add_argument("--cf", type=float, default=0.5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args(argv)
    seeds = args.seeds if args.seeds else range(args.draws)
    items = [(args.robot, s, args.cf) for s in seeds]
    rows = []
    print("draw | lambda true | identified | bound | nrmse, constant bound | identified bound")
    with ProcessPoolExecutor(args.jobs) as pool:
        for row in pool.map(one, items):
            rows.append(row)
            cells = [
                "trips" if row[f"{k}_nrmse"] is None else f"{row[f'{k}_nrmse']:.3f}"
                for k in ("constant", "identified")
            ]
            print(
                f"{row['seed']} | {row['ratio_true']:.3f} | {row['ratio_identified']:.3f} | "
                f"{row['identified_gain']:.3f} | {cells[0]} | {cells[1]}",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
