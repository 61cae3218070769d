"""The faithful law's band limits on random truth draws: how many runs stay stable (issue 11).

For each (damping corner, force filter) pair, each ``random`` draw of the robot's truth
(ffn.sim.profiles), the servo commissioned on that draw's arm and the draw's own friction
and gravity (``profile_estimates``), the tip push at the paper's three cases after 0.5 s of
position mode: the count of runs that do not trip, per case. The table of docs/robustness.md,
"Band limits".

    python benchmarks/band_limits.py --robot kr6r900 --first 100 --draws 20 \\
        --pairs 40,2 60,2 100,2 60,5
"""

from __future__ import annotations

import argparse
import warnings
from concurrent.futures import ProcessPoolExecutor
from functools import cache

from ffn.bench.profile_runs import PREROLL_S
from ffn.bench.suite import robot_model, suite_robots, suite_scenarios
from ffn.control import from_identification
from ffn.demo import PAPER_CASES
from ffn.ident import commission
from ffn.records import ArmModel
from ffn.sim.forces import Shifted
from ffn.sim.profiles import build_arm, profile, profile_estimates
from ffn.sim.run import run_on_arm


@cache
def _model(robot_name: str, seed: int) -> ArmModel:
    robot = robot_model(robot_name)
    prof = profile("random", seed)
    return commission(robot, build_arm(robot, prof)).arm_model(profile_estimates(robot, prof))


def _stable(task: tuple[str, int, float, float, tuple[float, float, float]]) -> bool:
    robot_name, seed, corner, force_hz, (cf, cd, cg) = task
    robot = robot_model(robot_name)
    bench_robot = next(r for r in suite_robots() if r.name == robot_name)
    scenario = next(s for s in suite_scenarios() if s.name == "tip-push")
    assert scenario.force is not None
    push = scenario.force.build(robot, bench_robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cf = 0.5 below the model-free law's lowest cf
        law = from_identification(
            _model(robot_name, seed), cf=cf, cd=cd, cg=cg,
            damping_corner_hz=corner, force_filter_hz=force_hz,
        )  # fmt: skip
    arm = build_arm(robot, profile("random", seed), force=Shifted(push, PREROLL_S))
    return run_on_arm(arm, law, scenario.duration_s, preroll_s=PREROLL_S).trip is None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kr6r900")
    parser.add_argument("--first", type=int, default=100, help="the first draw's seed")
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument(
        "--pairs", nargs="+", default=["40,2", "60,2", "100,2", "60,5"],
        help="damping corner and force filter [Hz], comma-separated (0: off)",
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    pairs = [tuple(float(x) for x in p.split(",")) for p in args.pairs]
    seeds = range(args.first, args.first + args.draws)
    print(f"| damping corner | force filter | stable of {args.draws} at (0.5, 0, 0) / (1, 0, 0) "
          "/ (1, 0.5, 0) |")  # fmt: skip
    print("|---|---|---|")
    with ProcessPoolExecutor(args.jobs) as pool:
        for corner, force_hz in pairs:
            counts = []
            for case in PAPER_CASES:
                tasks = [(args.robot, s, corner, force_hz, case) for s in seeds]
                counts.append(sum(pool.map(_stable, tasks)))
            print(f"| {corner:g} Hz | {force_hz:g} Hz | {' / '.join(map(str, counts))} |")


if __name__ == "__main__":
    main()
