"""The default law on the `matched` arm with chosen truth effects set (issue 11).

``--set FIELD=VALUE`` sets fields of the truth profile (ffn.sim.profiles.TruthProfile) on top
of `matched`; the servo is commissioned on that arm (``--model-option`` overrides what it
reports, e.g. the reference delay), the estimates are the profile's own friction and gravity,
``--law-option`` passes the law's own arguments. The demo push after 0.5 s of position mode,
nrmse against eq. (6) with the arm's true friction at the paper's three cases.

    python benchmarks/truth_effects.py --robots kr6r900 mk3s --set monitor_noise_fraction=0.01
    python benchmarks/truth_effects.py --robots kr6r900 --set reference_delay_periods=2 \
        physics=mujoco integrator=implicitfast physics_substeps=2 gear_elasticity=True
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import warnings
from typing import Any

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


def measure(
    robot_name: str,
    effects: dict[str, Any],
    model_options: dict[str, Any],
    law_options: dict[str, Any],
) -> list[tuple[tuple[float, float, float], str]]:
    """nrmse (or the trip) of each paper case on the arm with ``effects``."""
    robot = ffn.load_robot(robot_name)
    prof = dataclasses.replace(profile("matched", 0), name="chosen effects", **effects)
    model = commission(robot, build_arm(robot, prof)).arm_model(profile_estimates(robot, prof))
    model = dataclasses.replace(model, **model_options)
    push = demo_push(robot)
    out = []
    for cf, cd, cg in PAPER_CASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cf = 0.5 below the model-free law's lowest cf
            law = from_identification(model, cf=cf, cd=cd, cg=cg, **law_options)
        arm = build_arm(robot, prof, force=Shifted(push, PREROLL_S))
        real = run_on_arm(arm, law, DURATION_S, preroll_s=PREROLL_S)
        ideal = run_ideal(
            robot, cf=cf, cd=cd, cg=cg, duration_s=DURATION_S, force=push,
            friction=truth_friction(robot, prof),
        )  # fmt: skip
        shown = (
            f"trips at {real.trip_time_s:.3f} s ({real.trip_reason})"
            if real.trip
            else f"{nrmse(real, ideal):.4f}"
        )
        out.append(((cf, cd, cg), shown))
    return out


def _pairs(items: list[str]) -> dict[str, Any]:
    """FIELD=VALUE items, each value a Python literal (a string if it is none)."""
    out: dict[str, Any] = {}
    for item in items:
        field, _, text = item.partition("=")
        try:
            out[field] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[field] = text
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["kr6r900", "mk3s"])
    parser.add_argument("--set", nargs="*", default=[], help="truth profile FIELD=VALUE")
    parser.add_argument("--model-option", nargs="*", default=[], help="ArmModel FIELD=VALUE")
    parser.add_argument("--law-option", nargs="*", default=[], help="the law's NAME=VALUE")
    args = parser.parse_args()
    effects, options = _pairs(args.set), _pairs(args.model_option)
    law_options = _pairs(args.law_option)
    print(f"effects {effects}, model {options}, law {law_options}")
    print("| robot | (0.5, 0, 0) | (1, 0, 0) | (1, 0.5, 0) |")
    print("|---|---|---|---|")
    for name in args.robots:
        cells = " | ".join(shown for _, shown in measure(name, effects, options, law_options))
        print(f"| {name} | {cells} |")


if __name__ == "__main__":
    main()
