"""Does the arm keep gaining speed once the push is over? (issue 11, cf < 1 on random draws)

The bench calls a run ``stable`` when it ends inside the joint ranges; a tip push lasts
0.6 s. Eq. (6) at cd = 0 coasts once the push has ended (0.10 s), so its joint speed stays
constant; a realised arm whose speed keeps growing is being driven by the law, not by the
push. This script runs the default law's tip push on ``random`` draws (as ``ffn bench
--servo-profile random`` does: commissioned, the profile's own estimates, and since 4b0e6ee
at cf < 1 the inertia identified, which bounds the law's gain; docs/robustness.md's table
was measured before, with the constant bound) and on ``matched``, and prints, per run, the
joint-speed norm at the end over the one 20 ms after the push (both averaged over 20 ms),
realised and eq. (6), and the joint that grows most.

    python benchmarks/after_push_speed.py --robots kr6r900 mk3s --draws 20 --json PATH
"""

from __future__ import annotations

import argparse
import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from ffn.bench.plan import plan
from ffn.bench.profile_runs import run_on_profile
from ffn.bench.suite import robot_model
from ffn.sim import run_forcefree, run_ideal

#: The window over which a speed is averaged [s]. Chosen: 20 controller periods, as the
#: bench's rest measure (ffn.bench.runs.REST_WINDOW_S), long against the servo's ripple.
WINDOW_S = 0.02


def _speeds(dq: np.ndarray, t: np.ndarray, t_after: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean joint velocities over the window after ``t_after`` and over the run's last."""
    after = (t >= t_after) & (t < t_after + WINDOW_S)
    end = t > t[-1] - WINDOW_S
    return dq[after].mean(axis=0), dq[end].mean(axis=0)


def growth(real: Any, ideal: Any, t_force_end: float) -> dict[str, Any]:
    """The speed at the end over the speed after the push, realised and eq. (6)."""
    out: dict[str, Any] = {}
    for name, run in (("real", real), ("ideal", ideal)):
        t, dq = np.asarray(run.t), np.asarray(run.dq)
        first, last = _speeds(dq, t, t_force_end)
        out[f"{name}_growth"] = float(np.linalg.norm(last) / np.linalg.norm(first))
        if name == "real":
            per_joint = np.abs(last) / np.maximum(np.abs(first), 1e-9)
            moving = np.abs(last) > 0.01 * np.abs(last).max()
            out["joint"] = int(np.argmax(np.where(moving, per_joint, 0.0))) + 1
            out["joint_growth"] = float(per_joint[out["joint"] - 1])
    return out


def one(item: tuple[str, int | None]) -> list[dict[str, Any]]:
    """The tip push's runs at cd = 0 of one robot on one draw (None: ``matched``)."""
    robot_name, seed = item
    warnings.simplefilter("ignore")  # commissioning's notes, cf below the model-free bound
    robot = robot_model(robot_name)
    profile = "matched" if seed is None else "random"
    kw: dict[str, Any] = {"servo_profile": profile}
    if seed is not None:
        kw |= {"draws": 1, "seed": seed}
    tasks = plan(robots=[robot_name], laws=["faithful"], scenarios=["tip-push"], **kw)
    rows = []
    for task in (t for t in tasks if t.cd == 0.0):
        force = task.scenario.force.build(robot, task.robot)
        duration = task.scenario.duration_s
        if seed is None:
            real = run_forcefree(
                robot, cf=task.cf, cd=0.0, cg=0.0, duration_s=duration, force=force, law=task.law
            )
            ideal = run_ideal(robot, cf=task.cf, cd=0.0, cg=0.0, duration_s=duration, force=force)
        else:
            real, ideal, _, _, _ = run_on_profile(task, force, False)
        f = np.asarray(real.force).reshape(len(real.t), -1)
        t_end = float(np.asarray(real.t)[np.nonzero(np.linalg.norm(f, axis=1) > 0)[0].max()])
        row = {"robot": robot_name, "profile": profile, "seed": seed, "cf": task.cf}
        row |= {"stable": bool(real.stable), "t_force_end": t_end}
        rows.append(row | (growth(real, ideal, t_end) if real.stable else {}))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["kr6r900", "mk3s"])
    parser.add_argument("--draws", type=int, default=20, help="random draws 0..N-1")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args(argv)
    items = [(r, s) for r in args.robots for s in [None, *range(args.draws)]]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for found in pool.map(one, items):
            rows += found
    for robot in args.robots:
        for cf in sorted({r["cf"] for r in rows}):
            runs = [r for r in rows if r["robot"] == robot and r["cf"] == cf]
            (matched,) = (r for r in runs if r["seed"] is None)
            drawn = [r for r in runs if r["seed"] is not None and r["stable"]]
            g = np.array([r["real_growth"] for r in drawn])
            trips = sum(not r["stable"] for r in runs if r["seed"] is not None)
            print(
                f"{robot} cf={cf}: matched {matched.get('real_growth', float('nan')):.2f} "
                f"(joint {matched.get('joint')} {matched.get('joint_growth', float('nan')):.2f},"
                f" eq. (6) {matched.get('ideal_growth', float('nan')):.3f}); random: "
                f"{len(drawn)} ran, {trips} tripped, growth min/median/max "
                f"{g.min():.2f} / {np.median(g):.2f} / {g.max():.2f}, above 1.5 in "
                f"{int((g > 1.5).sum())}; eq. (6) "
                f"{min(r['ideal_growth'] for r in drawn):.3f}-"
                f"{max(r['ideal_growth'] for r in drawn):.3f}"
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
