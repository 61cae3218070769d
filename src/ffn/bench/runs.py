"""One run of the suite, and one identification: the work an executor hands to a worker.

A run drives a law on the simulated arm, integrates the ideal eq. (6) under the same force,
replays the law's step to time it, and measures the run against eq. (6) (docs/bench.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from functools import cache, partial
from pathlib import Path

import numpy as np

from ffn.bench.figures import replay_step_us
from ffn.bench.profile_runs import run_on_profile
from ffn.bench.records import Row, Task, Trace
from ffn.bench.safety_runs import run_safety
from ffn.bench.suite import SafetyScenario, robot_model
from ffn.demo import realised_cf
from ffn.metrics import (
    joint_nrmse,
    loaded_nrmse,
    max_tip_error_mm,
    nrmse,
    peak_tip_displacement_mm,
)
from ffn.records import Estimates, Trajectory
from ffn.robot import Robot
from ffn.runtime import RestHold
from ffn.sim import ForceSource, run_forcefree, run_ideal
from ffn.timing import DEFAULT_CONTROLLER_PERIOD_S

__all__ = [
    "PLOT_SAMPLES",
    "REST_SPEED_MM_S",
    "REST_WINDOW_S",
    "STILL_TIP_MM",
    "identify_one",
    "run_batch",
    "run_one",
]

#: A tip slower than this has come to rest [mm/s]. Chosen: 1 mm/s is below what an operator
#: sees as motion, and far above the numerical creep of a settled simulation.
REST_SPEED_MM_S = 1.0
#: An ideal tip that moves less than this has not moved [mm]: nrmse, which divides by the
#: ideal motion, is then not reported. Chosen: 1 nm, far below any push's motion and far
#: above the round-off of an arm held still.
STILL_TIP_MM = 1e-6
#: Window over which the final tip speed is averaged [s]. Chosen: 20 controller periods,
#: long enough to smooth the servo's ripple, short against any scenario.
REST_WINDOW_S = 0.02
#: Tip samples kept per trajectory for the plots. Chosen: enough for a smooth curve at a
#: figure's width, small enough to pass between processes cheaply.
PLOT_SAMPLES = 400


def run_one(task: Task) -> tuple[Row, Trace | None]:
    """Run one task: its row and, if the task asks, thinned tip traces for the plots."""
    robot = robot_model(task.robot.name)
    scenario = task.scenario
    if isinstance(scenario, SafetyScenario):  # supervised, measured its own way
        return run_safety(task, robot), None
    force = None if scenario.force is None else scenario.force.build(robot, task.robot)
    cf, cd, cg, duration_s = task.cf, task.cd, task.cg, scenario.duration_s
    if task.servo_profile != "matched":  # commissioned, run after a pre-roll: no replay
        real, ideal, clocks, cf_r, at_r = run_on_profile(task, force, task.model_path is not None)
        row = _row(task, robot, force, real, ideal, clocks, (math.nan, math.nan, None), cf_r, at_r)
        return row, (_trace(real, ideal) if task.keep_traces else None)
    est = None if task.model_path is None else _identified(task.robot.name, task.model_path)
    t0, c0 = time.perf_counter(), time.process_time()
    wrap = partial(RestHold, robot=robot) if task.rest_hold else None
    real = run_forcefree(
        robot, cf=cf, cd=cd, cg=cg, duration_s=duration_s, force=force, law=task.law,
        estimates=est, wrap=wrap,
    )  # fmt: skip
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ideal = run_ideal(robot, cf=cf, cd=cd, cg=cg, duration_s=duration_s, force=force)
    timing = replay_step_us(robot, task.law, task.cf, task.cd, task.cg, real, est)
    cf_r = _cf_realised(task.robot.name, task.law, cf, cd, cg, task.model_path)
    at_r = None
    if cf_r != cf and real.stable:
        at_r = run_ideal(robot, cf=cf_r, cd=cd, cg=cg, duration_s=duration_s, force=force)
    row = _row(task, robot, force, real, ideal, (wall, cpu), timing, cf_r, at_r)
    return row, (_trace(real, ideal) if task.keep_traces else None)


def run_batch(tasks: Sequence[Task]) -> list[tuple[Row, Trace | None]]:
    """:func:`run_one` on each task in turn, in one process: they share its caches."""
    return [run_one(task) for task in tasks]


def _row(
    task: Task,
    robot: Robot,
    force: ForceSource | None,
    real: Trajectory,
    ideal: Trajectory,
    clocks: tuple[float, float],
    timing: tuple[float, float, bool | None],
    cf_realised: float,
    at_realised: Trajectory | None,
) -> Row:
    """The measures of a run against its eq. (6) twin; ``clocks``: its wall and CPU time [s].

    ``cf_realised``: the law's; ``at_realised``: eq. (6) at it, where it differs from cf.
    """
    scenario = task.scenario
    wall, cpu = clocks
    step_med, step_p95, replay_same = timing
    simulated = float(real.t[-1]) if real.t.shape[0] else 0.0
    ideal_moves = peak_tip_displacement_mm(ideal) > STILL_TIP_MM
    drift = peak_tip_displacement_mm(real) if scenario.measure == "drift" else math.nan
    settle = scenario.measure == "settle"
    residual = _residual_speed_mm_s(real) if settle and real.stable else math.nan
    ideal_residual = _residual_speed_mm_s(ideal) if settle else math.nan
    worst, loaded, unloaded = _joints(robot, force, real, ideal, ideal_moves)
    return Row(
        robot=robot.name,
        law=task.law,
        scenario=scenario.name,
        measure=scenario.measure,
        cf=task.cf,
        cd=task.cd,
        cg=task.cg,
        estimates="exact" if task.model_path is None else "identified",
        nrmse=_finite(nrmse(real, ideal)) if ideal_moves else None,
        max_tip_error_mm=_finite(max_tip_error_mm(real, ideal)),
        drift_mm=_finite(drift),
        stable=real.stable,
        peak_force_n=float(np.linalg.norm(real.force, axis=1).max()),
        step_us_median=_finite(step_med),
        step_us_p95=_finite(step_p95),
        realtime_factor=simulated / wall if wall > 0 else None,
        # the same per second of this process's CPU time: what a machine of its own would
        # show (wall time also counts the time other processes held the core)
        realtime_factor_cpu=simulated / cpu if cpu > 0 else None,
        joints=robot.nq,
        force_frame=None if force is None else (force.frame or robot.tip_frame),
        duration_s=scenario.duration_s,
        peak_tip_displacement_mm=peak_tip_displacement_mm(real),
        ideal_peak_tip_displacement_mm=peak_tip_displacement_mm(ideal),
        ideal_within_limits=_within_limits(robot, ideal),
        residual_speed_mm_s=_finite(residual),
        ideal_residual_speed_mm_s=_finite(ideal_residual),
        came_to_rest=(residual < REST_SPEED_MM_S) if settle and real.stable else None,
        replay_matches_run=replay_same,
        trip_time_s=real.trip_time_s,
        trip_reason=real.trip_reason,
        cf_realised=cf_realised,
        servo_profile=task.servo_profile,
        draw_seed=task.draw_seed,
        worst_joint=worst,
        loaded_nrmse=loaded,
        unloaded_joints=unloaded,
        rest_hold=task.rest_hold,
        nrmse_at_cf_realised=(
            _finite(nrmse(real, at_realised))
            if at_realised is not None and real.stable and ideal_moves
            else None
        ),
    )


def _joints(
    robot: Robot,
    force: ForceSource | None,
    real: Trajectory,
    ideal: Trajectory,
    ideal_moves: bool,
) -> tuple[int | None, float | None, tuple[int, ...]]:
    """The worst joint, the loaded joints' nrmse and the unloaded moving joints (1-based)."""
    if force is None or not ideal_moves or not real.stable:
        return None, None, ()
    per = joint_nrmse(real, ideal)
    if np.isnan(per).all():
        return None, None, ()
    value, loaded = loaded_nrmse(robot, real, ideal, force.frame)
    unloaded = tuple(int(j) + 1 for j in np.flatnonzero(~np.isnan(per) & ~loaded))
    return int(np.nanargmax(per)) + 1, None if value is None else _finite(value), unloaded


@cache
def _cf_realised(
    name: str, law: str, cf: float, cd: float, cg: float, model_path: str | None
) -> float:
    """The cf a law realises on a suite robot (the same for every scenario of a set)."""
    est = None if model_path is None else _identified(name, model_path)
    return realised_cf(robot_model(name), cf=cf, cd=cd, cg=cg, law=law, estimates=est)


def _trace(real: Trajectory, ideal: Trajectory) -> Trace:
    """Tip travel of the run and of eq. (6), thinned to about PLOT_SAMPLES samples."""
    tr, dr = _thin(real.t, 1e3 * np.linalg.norm(real.tip - real.tip[0], axis=1))
    ti, di = _thin(ideal.t, 1e3 * np.linalg.norm(ideal.tip - ideal.tip[0], axis=1))
    trip = None
    if not real.stable:  # where it tripped, for a marker
        trip = (float(real.t[-1]), float(dr[-1]) if dr.size else 0.0)
    return Trace(t=tr, tip_mm=dr, t_ideal=ti, ideal_tip_mm=di, trip=trip)


def _residual_speed_mm_s(traj: Trajectory) -> float:
    """Tip speed at the end of a run, averaged over REST_WINDOW_S [mm/s]."""
    k = max(1, round(REST_WINDOW_S / DEFAULT_CONTROLLER_PERIOD_S))
    if traj.t.shape[0] <= k:
        return math.nan
    dt = traj.t[-1] - traj.t[-1 - k]
    return float(1e3 * np.linalg.norm(traj.tip[-1] - traj.tip[-1 - k]) / dt)


def _within_limits(robot: Robot, traj: Trajectory) -> bool:
    return bool(np.all(traj.q >= robot.lower_limits) and np.all(traj.q <= robot.upper_limits))


def _finite(x: float) -> float | None:
    """``x``, or None when it is not finite (JSON has no inf or nan)."""
    return x if math.isfinite(x) else None


def _thin(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, t.shape[0] // PLOT_SAMPLES)
    return t[::step].copy(), y[::step].copy()


@cache
def _identified(name: str, path: str) -> Estimates:
    from ffn.ident import load_estimates

    return load_estimates(path, robot_model(name))


def identify_one(name: str, folder: str, reuse: bool = False) -> tuple[str, str, float]:
    """Identify one suite robot on its simulated arm (section 2.4, no noise) and save it.

    With ``reuse``, a model already in ``folder`` that loads for the robot is kept instead
    (wall time 0): the folder is a cache (delete it to identify afresh).
    Returns the robot's name, the model file and the wall time [s].
    """
    from ffn.errors import FfnError
    from ffn.ident import identify, load_estimates, save_model

    robot = robot_model(name)
    cached = Path(folder) / f"{name}.json"
    if reuse and cached.exists():
        try:
            load_estimates(cached, robot)
            return name, str(cached), 0.0
        except FfnError:
            pass  # not a model of this robot (any more): identify afresh
    ident = identify(robot)
    path = save_model(Path(folder) / f"{name}.json", robot, ident.estimates())
    return name, str(path), float(ident.wall_s)
