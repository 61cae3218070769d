"""The default law on a truth profile with chosen truth effects set (issue 11).

``--set FIELD=VALUE`` sets fields of the truth profile (ffn.sim.profiles.TruthProfile) on top
of ``--profile`` (`matched` unless given); ``--seeds N`` runs noise seeds 0..N-1 of it and
adds their median (a trip counts as worst). The servo is commissioned on that arm
(``--model-option`` overrides what it reports, e.g. the reference delay), the estimates are
the profile's own friction and gravity, ``--law-option`` passes the law's own arguments.
The demo push after 0.5 s of position mode, nrmse against eq. (6) with the arm's true
friction at the paper's three cases.

    python benchmarks/truth_effects.py --robots kr6r900 mk3s --set monitor_noise_fraction=0.01
    python benchmarks/truth_effects.py --robots kr6r900 --set reference_delay_periods=2 \
        physics=mujoco integrator=implicitfast physics_substeps=2 gear_elasticity=True
    python benchmarks/truth_effects.py --robots kr6r900 --profile typical --seeds 6
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import math
import warnings
from typing import Any

import numpy as np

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
    base: str = "matched",
    seed: int = 0,
) -> list[tuple[float, str]]:
    """nrmse (inf if it tripped) and how it is shown, per paper case, on the arm with ``effects``.

    ``base`` and ``seed``: the profile the effects are set on, and its seed (the monitor
    noise's; a ``random`` profile's draw).
    """
    robot = ffn.load_robot(robot_name)
    prof = profile(base, seed)
    if effects:
        prof = dataclasses.replace(prof, name="chosen effects", **effects)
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
        value = nrmse(real, ideal)
        shown = (
            f"trips at {real.trip_time_s:.3f} s ({real.trip_reason})"
            if real.trip
            else f"{value:.4f}"
        )
        out.append((value, shown))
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
    parser.add_argument("--profile", default="matched", help="the profile the effects are set on")
    parser.add_argument("--seeds", type=int, default=0, help="run noise seeds 0..N-1")
    args = parser.parse_args()
    effects, options = _pairs(args.set), _pairs(args.model_option)
    law_options = _pairs(args.law_option)
    print(f"profile {args.profile}, effects {effects}, model {options}, law {law_options}")
    print("| robot | seed | (0.5, 0, 0) | (1, 0, 0) | (1, 0.5, 0) |")
    print("|---|---|---|---|---|")
    for name in args.robots:
        rows = []
        for seed in range(max(args.seeds, 1)):
            cases = measure(name, effects, options, law_options, args.profile, seed)
            rows.append([value for value, _ in cases])
            print(f"| {name} | {seed} | {' | '.join(shown for _, shown in cases)} |", flush=True)
        if args.seeds > 1:
            medians = np.median(np.array(rows), axis=0)
            shown = " | ".join("trips" if math.isinf(m) else f"{m:.4f}" for m in medians)
            print(f"| {name} | median | {shown} |")


if __name__ == "__main__":
    main()
