"""Micro-benchmark: one controller step and one plant step, against their Pinocchio floor.

Run: python benchmarks/bench_step.py [--json PATH] [--robots mk3s kr6r900]

Each operation is timed in batches of calls; the per-call time of every batch gives the
median and p95. The floor of a step is the Pinocchio calls the step cannot avoid, timed in
the same run on the same inputs, so that the ratio is meaningful on a shared, noisy machine.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import ffn
from ffn.control import ForceFreeController
from ffn.sim import Plant, Push, SimulatedArm, true_estimates

BATCH = 200  # calls per timed batch (chosen: ~1-5 ms per batch, far above timer resolution)
BATCHES = 150  # batches per measurement (chosen: a stable p95 in about a second)


def measure(fn: Callable[[], object]) -> tuple[float, float]:
    """Median and p95 per-call time [us] of ``fn`` over BATCHES batches of BATCH calls."""
    for _ in range(BATCH):  # warm-up
        fn()
    per_call = np.empty(BATCHES)
    for b in range(BATCHES):
        t0 = time.perf_counter_ns()
        for _ in range(BATCH):
            fn()
        per_call[b] = (time.perf_counter_ns() - t0) / BATCH / 1e3
    return float(np.median(per_call)), float(np.percentile(per_call, 95))


def bench_robot(name: str) -> list[dict[str, object]]:
    robot = ffn.load_robot(name)
    n = robot.nq
    model, data = robot.model, robot.model.createData()
    est = true_estimates(robot)
    rng = np.random.default_rng(0)
    q = robot.home + rng.normal(0, 0.05, n)
    dq = rng.normal(0, 0.2, n)
    mon = rng.normal(0, 0.1, n)
    zero = np.zeros(n)
    rows = []

    def row(op: str, fn: Callable[[], object], floor_name: str, floor: Callable[[], object]):
        med, p95 = measure(fn)
        fmed, fp95 = measure(floor)
        rows.append(
            {
                "robot": name,
                "op": op,
                "median_us": med,
                "p95_us": p95,
                "floor": floor_name,
                "floor_median_us": fmed,
                "floor_p95_us": fp95,
                "ratio_median": med / fmed,
            }
        )

    ctrl = ForceFreeController(
        robot.servo, est.friction, est.gravity, cf=1.0, cd=0.5, cg=0.2, law="paper"
    )
    row(
        "controller step (paper law)",
        lambda: ctrl.step(q, dq, mon),
        "computeJointTorqueRegressor",
        lambda: pin.computeJointTorqueRegressor(model, data, q, zero, zero),
    )

    # The plant holds still under its gravity torque, so every timed step sees the same state.
    plant = Plant(robot)
    plant.reset(q)
    hold = plant.gravity(q)
    row(
        "plant step, no force",
        lambda: plant.step(hold, None, 2.5e-4),
        "aba",
        lambda: pin.aba(model, data, q, zero, hold),
    )

    fid = robot.tip_frame_id
    force = np.zeros(3)  # a zero force: the same work as any force, and the arm stays still

    def plant_step_force() -> None:
        plant.step(hold, plant.external_torque(force, fid), 2.5e-4)

    def aba_jac_floor() -> None:
        pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.aba(model, data, q, zero, hold)

    row("plant step, tip force", plant_step_force, "computeFrameJacobian + aba", aba_jac_floor)

    # Whole simulated controller period (4 servo substeps under a push): real-time factor.
    push = Push.create(10.0, (-1, 0, 0), 0.0, 0.01, 1e6, 0.01)
    arm = SimulatedArm(robot, force=push)
    arm.write_reference(robot.home)
    med, p95 = measure(arm.wait)
    rows.append(
        {
            "robot": name,
            "op": "simulated 1 ms period (4 servo steps, push on)",
            "median_us": med,
            "p95_us": p95,
            "floor": "real time (1000 us)",
            "floor_median_us": 1000.0,
            "floor_p95_us": 1000.0,
            "ratio_median": med / 1000.0,
            "realtime_factor": 1000.0 / med,
        }
    )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["mk3s", "kr6r900"])
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = [r for name in args.robots for r in bench_robot(name)]
    print(
        f"{'robot':9} {'operation':46} {'median':>8} {'p95':>8}   {'floor':36} "
        f"{'median':>8} {'ratio':>6}"
    )
    for r in rows:
        print(
            f"{r['robot']:9} {r['op']:46} {r['median_us']:8.2f} {r['p95_us']:8.2f}   "
            f"{r['floor']:36} {r['floor_median_us']:8.2f} {r['ratio_median']:6.2f}"
        )
    print("times in microseconds per call; ratio = median / floor median")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"results": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
