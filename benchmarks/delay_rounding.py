"""Random draws with their reference delay made whole: what a sub-period delay costs (issue 11).

A ``random`` truth draw's reference transport delay is any value in 0-2 controller periods,
applied at the servo's next sample (quarter periods at the default timing, docs/truth.md).
Up to e4d9f9d the law predicted across whole periods only, and commissioning picked the
whole number of periods that fitted best; now both take the part of a period too
(docs/robustness.md, "A reference part of the way into a period", which ran this script at
e4d9f9d). It runs the tip push at one case on the draws given, each three ways, changing
the truth only:

- **as drawn**: the bench's run;
- **floor** / **ceil**: the draw's delay (rounded to servo samples as the truth applies it)
  set to the whole period below / above it; a draw already whole runs as drawn.

Each arm is commissioned anew and the law built from what commissioning measured, as
``ffn bench`` does. ``--law faithful-identified`` builds the identified-inertia law
instead, on the dynamics that ``ffn.ident.identify_dynamics`` measures on each draw's arm
(with the profile's own friction and gravity), ``--force-filter-hz`` its low-pass corner.

    python benchmarks/delay_rounding.py --robot mk3s --draws 100 --cf 0.5
    python benchmarks/delay_rounding.py --robot kr6r900 --seeds 5 14 36 --cf 0.5
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from ffn.bench.plan import plan
from ffn.bench.profile_runs import commissioned_model, run_law_on
from ffn.bench.suite import ROBOTS, robot_model
from ffn.control import from_identification
from ffn.ident import commission, identify_dynamics
from ffn.metrics import nrmse
from ffn.sim.profiles import build_arm, profile, profile_estimates
from ffn.sim.transport import delay_steps
from ffn.timing import Timing

#: The ways each draw runs: name -> how its delay [periods] becomes the truth's.
WAYS = ("as drawn", "floor", "ceil")
#: The laws this script builds.
LAWS = ("faithful", "faithful-identified")


def _law(robot: Any, prof: Any, case: tuple[float, float, float], name: str, ff: float | None):
    """The law built on what was measured on ``prof``'s arm."""
    cf, cd, cg = case
    if name == "faithful":
        return from_identification(commissioned_model(robot, prof), cf=cf, cd=cd, cg=cg), None
    est = profile_estimates(robot, prof)
    comm = commission(robot, build_arm(robot, prof))
    dyn = identify_dynamics(robot, build_arm(robot, prof), estimates=est, commissioning=comm)
    model = dyn.arm_model(robot, comm.arm_model(est))
    options = {} if ff is None else {"force_filter_hz": ff}
    law = from_identification(model, cf=cf, cd=cd, cg=cg, law=name, **options)
    return law, float(dyn.heldout_torque_error_pct)


def run_draw(job: tuple[str, int, tuple[float, float, float], str, float | None]) -> dict[str, Any]:
    """One draw, the three ways: stable, trip reason, nrmse, and the delays involved."""
    robot_name, seed, case, law_name, ff = job
    warnings.simplefilter("ignore")  # the commissioning's notes on what it could not tell
    (task,) = (
        t
        for t in plan(
            robots=[robot_name],
            laws=["faithful"],
            scenarios=["tip-push"],
            servo_profile="random",
            draws=1,
            seed=seed,
        )
        if (t.cf, t.cd, t.cg) == case
    )
    robot = robot_model(robot_name)
    drawn = profile("random", seed)
    substeps = Timing().substeps
    delay = delay_steps(drawn.reference_delay_periods, substeps) / substeps  # as applied
    out: dict[str, Any] = {"seed": seed, "reference_delay_periods": delay}
    for way in WAYS:
        whole = {"floor": math.floor(delay), "ceil": math.ceil(delay)}.get(way)
        if whole is not None and whole == delay:
            out[way] = out["as drawn"]
            continue
        prof = (
            drawn
            if whole is None
            else dataclasses.replace(drawn, reference_delay_periods=float(whole))
        )
        law, heldout = _law(robot, prof, case, law_name, ff)
        force = task.scenario.force.build(robot, task.robot)
        real, ideal, _ = run_law_on(task, force, prof, law)
        out[way] = {
            "stable": bool(real.stable),
            "trip_reason": real.trip_reason,
            "nrmse": float(nrmse(real, ideal)) if real.stable else None,
            "law_reference_delay": int(getattr(law, "reference_delay", -1)),
            "heldout_torque_error_pct": heldout,
        }
    return out


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", required=True, choices=[r.name for r in ROBOTS])
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--draws", type=int, help="draws 0..N-1")
    which.add_argument("--seeds", type=int, nargs="+", help="these draws")
    p.add_argument("--cf", type=float, default=0.5, help="the case (cf, 0, 0); default 0.5")
    p.add_argument("--law", choices=LAWS, default="faithful")
    p.add_argument("--force-filter-hz", type=float, default=None)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--json", default=None, help="write the runs here")
    args = p.parse_args(argv)
    if args.draws is not None and args.draws < 1:
        p.error(f"--draws must be at least 1, got {args.draws}")
    if args.seeds is not None and min(args.seeds) < 0:
        p.error(f"--seeds must be non-negative, got {min(args.seeds)}")
    if args.jobs < 1:
        p.error(f"--jobs must be at least 1, got {args.jobs}")
    if args.cf not in (0.5, 1.0):
        p.error(f"--cf must be 0.5 or 1 (the tip push's cases with cd = 0), got {args.cf}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    seeds = list(range(args.draws)) if args.draws is not None else args.seeds
    case = (args.cf, 0.0, 0.0)
    jobs = [(args.robot, s, case, args.law, args.force_filter_hz) for s in seeds]
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(run_draw, jobs))
    print(f"{args.robot}, tip push at {case}, law {args.law}: {len(runs)} draws")
    print(f"{'draw':>5} {'delay':>6}  " + "  ".join(f"{w:>24}" for w in WAYS))
    for r in runs:
        cells = ["stable" if r[w]["stable"] else "trips: " + r[w]["trip_reason"][:17] for w in WAYS]
        if any(not r[w]["stable"] for w in WAYS) or args.seeds is not None:
            print(
                f"{r['seed']:>5} {r['reference_delay_periods']:>6.2f}  "
                + "  ".join(f"{c:>24}" for c in cells)
            )
    for w in WAYS:
        stable = sum(r[w]["stable"] for r in runs)
        print(f"{w}: stable in {stable} of {len(runs)}")
    print(f"({time.perf_counter() - start:.0f} s)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(runs, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
