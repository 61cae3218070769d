"""The default law under monitor noise of 1 % of the largest gravity torque (issue 11).

The `matched` arm with only the monitor's noise raised to ``--fraction`` of its largest
gravity torque (docs/truth.md, ``monitor_noise_fraction``): the servo commissioned on that
arm (which measures the noise and makes the law average from its start), the profile's own
friction and gravity, the demo push after 0.5 s of position mode, nrmse against eq. (6) at
the paper's three cases.

    python benchmarks/monitor_noise.py [--robots kr6r900 mk3s] [--fraction 0.01]
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import ffn
from ffn.bench.profile_runs import PREROLL_S
from ffn.control import from_identification
from ffn.demo import PAPER_CASES, demo_push
from ffn.ident import commission
from ffn.metrics import nrmse
from ffn.sim import run_ideal
from ffn.sim.forces import Shifted
from ffn.sim.profiles import build_arm, profile, profile_estimates, truth_friction
from ffn.sim.run import run_on_arm

DURATION_S = 0.6  # the demo's run (ffn.demo.DEMO_DURATION_S)


def measure(robot_name: str, fraction: float) -> list[tuple[tuple[float, float, float], str]]:
    """nrmse (or the trip) of each paper case on the noisy arm."""
    robot = ffn.load_robot(robot_name)
    prof = dataclasses.replace(
        profile("matched", 0), name="noisy monitor", monitor_noise_fraction=fraction
    )
    model = commission(robot, build_arm(robot, prof)).arm_model(profile_estimates(robot, prof))
    push = demo_push(robot)
    out = []
    for cf, cd, cg in PAPER_CASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cf = 0.5 below the model-free law's lowest cf
            law = from_identification(model, cf=cf, cd=cd, cg=cg)
        arm = build_arm(robot, prof, force=Shifted(push, PREROLL_S))
        real = run_on_arm(arm, law, DURATION_S, preroll_s=PREROLL_S)
        ideal = run_ideal(
            robot, cf=cf, cd=cd, cg=cg, duration_s=DURATION_S, force=push,
            friction=truth_friction(robot, prof),
        )  # fmt: skip
        shown = f"trips: {real.trip_reason}" if real.trip else f"{nrmse(real, ideal):.4f}"
        out.append(((cf, cd, cg), shown))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["kr6r900", "mk3s"])
    parser.add_argument("--fraction", type=float, default=0.01)
    args = parser.parse_args()
    print("| robot | noise | (0.5, 0, 0) | (1, 0, 0) | (1, 0.5, 0) |")
    print("|---|---|---|---|---|")
    for name in args.robots:
        cells = " | ".join(shown for _, shown in measure(name, args.fraction))
        print(f"| {name} | {100 * args.fraction:g} % of max gravity | {cells} |")


if __name__ == "__main__":
    main()
