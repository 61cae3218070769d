"""Which truth effects set the cf = 1 push rows' nrmse on `typical` (issue 11).

The bench's tip and middle-link pushes at (1, 0, 0) and (1, 0.5, 0) on the `typical` profile
(noise seed 0), the servo commissioned on each variant's arm and the profile's own friction
and gravity as estimates (as ``ffn bench --servo-profile typical`` runs them), under four
variants of the truth:

- ``as is``: the profile;
- ``no Coulomb``: the robot file's Coulomb friction set to 0 (truth and estimates alike, so
  the static friction too; the viscous friction stays);
- ``exact sensing``: no monitor noise, bias or quantisation, exact encoder positions;
- ``both``: the two together.

Each row prints the nrmse and the loaded joints' nrmse (ffn.metrics.loaded_nrmse) with the
joint that sets each. Runs the robots in parallel on ``--jobs`` processes.

    python benchmarks/unloaded_joints.py --robots ur10 panda --json /tmp/unloaded.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from ffn.bench.profile_runs import PREROLL_S
from ffn.bench.records import PushSpec
from ffn.bench.suite import ROBOTS, BenchRobot, robot_model
from ffn.control import from_identification
from ffn.ident import commission
from ffn.metrics import joint_nrmse, loaded_nrmse
from ffn.models.friction import FrictionModel
from ffn.sim import run_ideal
from ffn.sim.forces import Shifted
from ffn.sim.profiles import build_arm, profile, profile_estimates, truth_friction
from ffn.sim.run import run_on_arm

DURATION_S = 0.6  # the bench's push scenarios (ffn.demo.DEMO_DURATION_S)
CASES = ((1.0, 0.0, 0.0), (1.0, 0.5, 0.0))  # the bench's cf = 1 push sets
EXACT_SENSING = {
    "monitor_noise_fraction": 0.0,
    "monitor_bias_fraction": 0.0,
    "monitor_quantum_fraction": 0.0,
    "encoder_bits": None,
}
#: variant name: (Coulomb friction scale, profile fields set)
VARIANTS: dict[str, tuple[float, dict[str, Any]]] = {
    "as is": (1.0, {}),
    "no Coulomb": (0.0, {}),
    "exact sensing": (1.0, EXACT_SENSING),
    "both": (0.0, EXACT_SENSING),
}


def measure(bench: BenchRobot, variant: str) -> list[dict[str, Any]]:
    """The variant's four push rows on ``bench``'s robot."""
    robot = robot_model(bench.name)
    scale, fields = VARIANTS[variant]
    if scale != 1.0:
        fr = robot.friction
        friction = FrictionModel.create(fr.viscous, scale * fr.coulomb, robot.nq, fr.sign_band)
        robot = dataclasses.replace(robot, friction=friction)
    prof = profile("typical", 0)
    if fields:
        prof = dataclasses.replace(prof, name="typical, " + variant, **fields)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the commissioning's notes on what it could not tell
        model = commission(robot, build_arm(robot, prof)).arm_model(profile_estimates(robot, prof))
    rows = []
    for where in ("tip", "middle"):
        force = PushSpec(where).build(robot, bench)
        for cf, cd, cg in CASES:
            law = from_identification(model, cf=cf, cd=cd, cg=cg)
            arm = build_arm(robot, prof, force=Shifted(force, PREROLL_S))
            real = run_on_arm(arm, law, DURATION_S, preroll_s=PREROLL_S)
            friction = truth_friction(robot, prof)
            ideal = run_ideal(
                robot, cf=cf, cd=cd, cg=cg, duration_s=DURATION_S, force=force, friction=friction
            )
            per = joint_nrmse(real, ideal)
            loaded_value, loaded = loaded_nrmse(robot, real, ideal, force.frame)
            masked = np.where(loaded, per, np.nan)
            rows.append(
                {
                    "robot": bench.name,
                    "variant": variant,
                    "push": where,
                    "case": [cf, cd, cg],
                    "stable": real.stable,
                    "nrmse": float(np.nanmax(per)),
                    "worst_joint": int(np.nanargmax(per)) + 1,
                    "loaded_nrmse": loaded_value,
                    "loaded_worst_joint": None
                    if loaded_value is None
                    else int(np.nanargmax(masked)) + 1,
                }
            )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=[b.name for b in ROBOTS])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args(argv)
    known = {b.name: b for b in ROBOTS}
    unknown = [r for r in args.robots if r not in known]
    if unknown:
        parser.error(f"unknown robot(s) {', '.join(unknown)}; known: {', '.join(known)}")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    work = [(known[r], v) for r in args.robots for v in VARIANTS]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(measure, *zip(*work, strict=True)))
    rows = [row for part in results for row in part]
    print("| robot | push | (cf, cd, cg) | " + " | ".join(VARIANTS) + " |")
    print("|---|---|---|" + "---:|" * len(VARIANTS))
    for robot in args.robots:
        for where in ("tip", "middle"):
            for case in CASES:
                cells = []
                for variant in VARIANTS:
                    (r,) = (
                        x
                        for x in rows
                        if (x["robot"], x["variant"], x["push"]) == (robot, variant, where)
                        and tuple(x["case"]) == case
                    )
                    loaded = r["loaded_nrmse"]
                    cells.append(
                        ("trips" if not r["stable"] else f"{r['nrmse']:.3g} (j{r['worst_joint']})")
                        + (" / -" if loaded is None else f" / {loaded:.3g}")
                    )
                print(f"| {robot} | {where} | {case} | " + " | ".join(cells) + " |")
    print("cells: nrmse (the joint that sets it) / the loaded joints' nrmse")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
