"""The benchmark suite behind ``ffn bench``: robots x laws x coefficient sets x scenarios.

The suite itself (which robots, which scenarios) is a registry of frozen records in
``benchmarks/suite.py``; this module holds the record types and the engine that runs them.
Each run drives a law on the simulated arm, integrates the ideal eq. (6) under the same
force, and reports the fidelity (``nrmse``, worst tip error), the drift at rest, whether the
arm came to rest after a release, the peak force, the controller's step time and the
simulator's speed. docs/bench.md describes every measure.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import importlib.util
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import cache, partial
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from ffn._validate import scalar
from ffn.control.forcefree import DEFAULT_LAW, LAWS, ForceFreeController
from ffn.demo import PUSH_HOLD_S, PUSH_RELEASE_S, PUSH_RISE_S, PUSH_START_S
from ffn.errors import ConfigurationError, ParameterError
from ffn.metrics import max_tip_error_mm, nrmse, peak_tip_displacement_mm
from ffn.robot import Robot, load_robot
from ffn.sim.forces import Push
from ffn.sim.loop import (
    DEFAULT_CONTROLLER_PERIOD_S,
    DEFAULT_SERVO_PERIOD_S,
    SimulatedArm,
    Trajectory,
    make_controller,
    run_forcefree,
    run_ideal,
)
from ffn.sim.truth import Estimates

__all__ = [
    "ESTIMATES",
    "REST_SPEED_MM_S",
    "BenchRobot",
    "Figures",
    "Scenario",
    "SuiteResult",
    "Task",
    "compare",
    "default_laws",
    "load_suite",
    "measure_figures",
    "plan",
    "plot_suite",
    "replay_step_us",
    "run_one",
    "run_suite",
    "suite_robots",
    "suite_scenarios",
    "summary_lines",
    "to_markdown",
]

#: What the laws run on: the simulator's truth, or a model identified on the simulated arm.
ESTIMATES = ("exact", "identified")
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
#: Controller steps replayed to time the step. Chosen: 2000 samples give a stable p95 and
#: cost about 20-40 ms per run; they include the push of every push scenario (it ends at
#: 0.1 s).
REPLAY_STEPS = 2000
#: Untimed steps before a replay. Chosen: a few hundred microseconds of calls, enough to
#: bring the code and the data it touches into the caches.
WARMUP_STEPS = 50
#: Timed calls per operation for the suite's figures, after as many untimed ones. Chosen:
#: 2000 single calls give a median stable to a few percent in 0.005-0.1 s per operation.
#: Each call is timed on its own (not in batches, as benchmarks/bench_step.py does) so that
#: on a loaded machine the calls during which the process was descheduled fall in the tail,
#: not in the median.
FIGURE_CALLS = 2000
#: Tip samples kept per trajectory for the plots. Chosen: enough for a smooth curve at a
#: figure's width, small enough to pass between processes cheaply.
PLOT_SAMPLES = 400

Measure = Literal["fidelity", "drift", "settle"]
Where = Literal["tip", "middle", "none"]


@dataclass(frozen=True)
class BenchRobot:
    """A robot of the suite.

    Attributes:
        name: its registry name (``robots/<name>/robot.toml``).
        middle_frame: a frame on a middle link, where the middle-link push acts
            (section 4.1 (iii): the arm yields wherever it is pushed).
        quick: whether ``--quick`` runs it.
        six_axis: whether it stands for the 6-axis industrial arm in the suite's figures.

    """

    name: str
    middle_frame: str
    quick: bool = False
    six_axis: bool = False


@dataclass(frozen=True)
class Scenario:
    """One scenario: what force acts where, for how long, and what is measured.

    Attributes:
        name: short name, used in the tables and ``--json``.
        where: ``"tip"`` or ``"middle"`` (the push's frame), or ``"none"`` (no force).
        duration_s: simulated time [s].
        coefficients: the (cf, cd, cg) sets it runs.
        measure: ``"fidelity"`` (nrmse against eq. (6)), ``"drift"`` (tip travel with no
            force) or ``"settle"`` (fidelity, and whether the arm came to rest at the end).
        quick: whether ``--quick`` runs it.
        description: one line for people.

    """

    name: str
    where: Where
    duration_s: float
    coefficients: tuple[tuple[float, float, float], ...]
    measure: Measure
    quick: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        """Refuse a record that cannot run."""
        if self.where not in ("tip", "middle", "none"):
            raise ParameterError(
                f"scenario {self.name!r}: where must be 'tip', 'middle' or 'none', "
                f"got {self.where!r}"
            )
        if self.measure not in ("fidelity", "drift", "settle"):
            raise ParameterError(
                f"scenario {self.name!r}: measure must be 'fidelity', 'drift' or 'settle', "
                f"got {self.measure!r}"
            )
        scalar("duration_s", self.duration_s, positive=True)
        if not self.coefficients:
            raise ParameterError(f"scenario {self.name!r}: needs at least one (cf, cd, cg)")
        for cf, cd, cg in self.coefficients:
            scalar("cf", cf, positive=True)
            scalar("cd", cd, nonnegative=True)
            scalar("cg", cg, nonnegative=True)
        if (self.where == "none") != (self.measure == "drift"):
            raise ParameterError(
                f"scenario {self.name!r}: a drift scenario has no force and only it "
                f"(where={self.where!r}, measure={self.measure!r})"
            )


@dataclass(frozen=True)
class Task:
    """One run of the suite: a robot, a law, a coefficient set and a scenario."""

    robot: BenchRobot
    law: str
    scenario: Scenario
    cf: float
    cd: float
    cg: float
    keep_traces: bool = False
    model_path: str | None = None  # an identified model (ffn.ident.save_model); None: exact


@dataclass(frozen=True)
class Figures:
    """The suite's two headline figures, measured in the main process after the runs.

    Attributes:
        robot: the 6-axis arm they were measured on.
        floor: the Pinocchio call a step needs (the gravity estimate's regressor).
        floor_us: its median time [us].
        step_us: median controller step per law [us], in the order the laws ran.
        servo_period_s: the simulator's servo period [s].
        period_us: median wall time of one simulated controller period, push on [us].
        realtime_factor: controller period / period_us (goal: 10 or more, 50 better).

    """

    robot: str
    floor: str
    floor_us: float
    step_us: tuple[tuple[str, float], ...]
    servo_period_s: float
    period_us: float
    realtime_factor: float

    def as_dict(self) -> dict[str, object]:
        """The JSON record."""
        return {
            "robot": self.robot,
            "floor": self.floor,
            "floor_us": self.floor_us,
            "steps": [
                {"law": law, "step_us": us, "ratio_to_floor": us / self.floor_us}
                for law, us in self.step_us
            ],
            "servo_period_s": self.servo_period_s,
            "period_us": self.period_us,
            "realtime_factor": self.realtime_factor,
        }

    def lines(self) -> list[str]:
        """One line per law's step, one for the simulator, for people."""
        out = [
            f"controller step, law {law} on {self.robot}: median {us:.2f} us against "
            f"{self.floor_us:.2f} us for {self.floor}: {us / self.floor_us:.1f}x (goal <= 3x)"
            for law, us in self.step_us
        ]
        out.append(
            f"simulator on {self.robot} at a {1e3 * self.servo_period_s:g} ms servo period: "
            f"{self.period_us:.0f} us per simulated {1e3 * DEFAULT_CONTROLLER_PERIOD_S:g} ms, "
            f"{self.realtime_factor:.1f}x real time (goal >= 10x, 50x)"
        )
        return out


@dataclass(frozen=True)
class SuiteResult:
    """Every row of a suite run, with its figures and timing."""

    rows: list[dict[str, Any]]
    figures: Figures | None
    wall_s: float
    jobs: int
    quick: bool
    laws: tuple[str, ...]
    traces: dict[tuple[str, str, str, float, float, float], dict[str, np.ndarray]] = field(
        default_factory=dict
    )
    load_average: tuple[float, float] | None = None
    estimates: str = "exact"

    def as_dict(self) -> dict[str, object]:
        """The ``--json`` document."""
        return {
            "suite": "quick" if self.quick else "full",
            "laws": list(self.laws),
            "default_law": DEFAULT_LAW,
            "estimates": self.estimates,
            "jobs": self.jobs,
            "wall_s": self.wall_s,
            "cpu_count": os.cpu_count(),
            "load_average_1min": None if self.load_average is None else list(self.load_average),
            "figures": None if self.figures is None else self.figures.as_dict(),
            "results": self.rows,
        }


# -- the registry ------------------------------------------------------------------------


def _suite_path() -> Path:
    """``benchmarks/suite.py`` of the repository (an editable install or a checkout)."""
    return Path(__file__).resolve().parents[2] / "benchmarks" / "suite.py"


@cache
def load_suite() -> ModuleType:
    """The suite registry module: ``ROBOTS`` and ``SCENARIOS``.

    The installed wheel ships ``benchmarks/suite.py`` as ``ffn._bench_suite`` (pyproject's
    force-include); a checkout or an editable install reads the file itself.
    """
    try:
        return importlib.import_module("ffn._bench_suite")
    except ImportError:
        pass
    path = _suite_path()
    spec = importlib.util.spec_from_file_location("ffn_bench_suite", path)
    if spec is None or spec.loader is None or not path.is_file():
        raise ConfigurationError(f"benchmark suite registry not found at {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def suite_robots() -> tuple[BenchRobot, ...]:
    """The robots of the suite, in the registry's order."""
    return tuple(load_suite().ROBOTS)


def suite_scenarios() -> tuple[Scenario, ...]:
    """The scenarios of the suite, in the registry's order."""
    return tuple(load_suite().SCENARIOS)


def default_laws() -> tuple[str, ...]:
    """The paper's literal law and the default law (once if they are the same)."""
    return tuple(dict.fromkeys(("paper", DEFAULT_LAW)))


def plan(
    *,
    quick: bool = False,
    robots: Sequence[str] | None = None,
    laws: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    keep_traces: bool = False,
) -> list[Task]:
    """The runs of a suite, longest first; ParameterError for an unknown name."""
    all_robots = suite_robots()
    all_scenarios = suite_scenarios()
    by_robot = {r.name: r for r in all_robots}
    by_scenario = {s.name: s for s in all_scenarios}
    if robots:
        _known("robot", robots, by_robot)
        chosen_robots = [by_robot[n] for n in dict.fromkeys(robots)]
    else:
        chosen_robots = [r for r in all_robots if r.quick or not quick]
    if scenarios:
        _known("scenario", scenarios, by_scenario)
        chosen_scenarios = [by_scenario[n] for n in dict.fromkeys(scenarios)]
    else:
        chosen_scenarios = [s for s in all_scenarios if s.quick or not quick]
    chosen_laws = tuple(dict.fromkeys(laws)) if laws else default_laws()
    _known("law", chosen_laws, LAWS)
    tasks = [
        Task(robot, law, scenario, cf, cd, cg, keep_traces)
        for robot in chosen_robots
        for law in chosen_laws
        for scenario in chosen_scenarios
        for cf, cd, cg in scenario.coefficients
    ]
    tasks.sort(key=lambda t: -t.scenario.duration_s)  # long runs first: the pool ends evenly
    return tasks


def _known(what: str, names: Iterable[str], known: dict[str, Any]) -> None:
    for name in names:
        if name not in known:
            raise ParameterError(
                f"unknown {what} {name!r} for ffn bench; known: {', '.join(sorted(known))}"
            )


# -- one run -----------------------------------------------------------------------------


@cache
def _robot(name: str) -> Robot:
    return load_robot(name)


def _push(robot: Robot, bench: BenchRobot, scenario: Scenario) -> Push | None:
    """The demo's push profile (ffn.demo.demo_push) at the scenario's frame."""
    if scenario.where == "none":
        return None
    frame = None if scenario.where == "tip" else bench.middle_frame
    if frame is not None:
        robot.frame_id(frame)  # ParameterError naming the frames if the registry is wrong
    return Push.create(
        robot.demo_push_n,
        (-1.0, 0.0, 0.0),
        PUSH_START_S,
        PUSH_RISE_S,
        PUSH_HOLD_S,
        PUSH_RELEASE_S,
        frame=frame,
    )


def _controller(
    robot: Robot, law: str, cf: float, cd: float, cg: float, estimates: Estimates | None = None
) -> ForceFreeController:
    """A fresh controller as run_forcefree builds one (P-PI servo; exact estimates if None).

    An oracle law gets a zero external torque: for the replay's timing it costs the same as
    the simulator's own oracle.
    """
    zero = np.zeros(robot.nq)
    return make_controller(
        robot, cf=cf, cd=cd, cg=cg, law=law, estimates=estimates, external_torque=lambda: zero
    )


def replay_step_us(
    robot: Robot,
    law: str,
    cf: float,
    cd: float,
    cg: float,
    run: Trajectory,
    estimates: Estimates | None = None,
) -> tuple[float, float, bool]:
    """Median and p95 [us] of the controller step replayed on a run's recorded inputs.

    A fresh controller sees the run's q, dq and torque monitor in order, so its state goes
    through the same values as in the run; the third value says whether its commands equal
    the recorded ones (they do for every law that depends on these inputs only).
    """
    k = min(REPLAY_STEPS, run.q.shape[0])
    q, dq, mon = (np.ascontiguousarray(a[:k]) for a in (run.q, run.dq, run.tau_monitor))
    warm = _controller(robot, law, cf, cd, cg, estimates)
    for _ in range(WARMUP_STEPS):  # caches and allocator warm, on the run's first sample
        warm.step(q[0], dq[0], mon[0])
    ctrl = _controller(robot, law, cf, cd, cg, estimates)
    ns = np.empty(k)
    out = np.empty((k, robot.nq))
    clock = time.perf_counter_ns
    try:
        for i in range(k):
            t0 = clock()
            qd = ctrl.step(q[i], dq[i], mon[i])
            ns[i] = clock() - t0
            out[i] = qd
    except ParameterError:  # a tripped run's last, non-finite sample
        ns, out, k = ns[:i], out[:i], i
    if k == 0:
        return math.nan, math.nan, False
    same = bool(np.array_equal(out, run.qd[:k]))
    ns = np.maximum(ns - _timer_cost_ns(), 0.0)
    return float(np.median(ns) / 1e3), float(np.percentile(ns, 95) / 1e3), same


def _timer_cost_ns(calls: int = 1000) -> float:
    """Median cost of a perf_counter_ns pair around nothing [ns] (1000 pairs, chosen)."""
    clock = time.perf_counter_ns
    empty = np.empty(calls)
    for i in range(calls):
        t0 = clock()
        empty[i] = clock() - t0
    return float(np.median(empty))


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
    return x if math.isfinite(x) else None


def _thin(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, t.shape[0] // PLOT_SAMPLES)
    return t[::step].copy(), y[::step].copy()


def run_one(task: Task) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """Run one task: its JSON row and, if asked, thinned tip traces for the plots."""
    robot = _robot(task.robot.name)
    scenario = task.scenario
    force = _push(robot, task.robot, scenario)
    common: dict[str, Any] = {
        "cf": task.cf,
        "cd": task.cd,
        "cg": task.cg,
        "duration_s": scenario.duration_s,
        "force": force,
    }
    est = None if task.model_path is None else _identified(task.robot.name, task.model_path)
    t0, c0 = time.perf_counter(), time.process_time()
    real = run_forcefree(robot, law=task.law, estimates=est, **common)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ideal = run_ideal(robot, **common)
    step_med, step_p95, replay_same = replay_step_us(
        robot, task.law, task.cf, task.cd, task.cg, real, est
    )
    simulated = float(real.t[-1]) if real.t.shape[0] else 0.0
    ideal_moves = peak_tip_displacement_mm(ideal) > STILL_TIP_MM
    drift = peak_tip_displacement_mm(real) if scenario.measure == "drift" else math.nan
    settle = scenario.measure == "settle"
    residual = _residual_speed_mm_s(real) if settle and real.stable else math.nan
    ideal_residual = _residual_speed_mm_s(ideal) if settle else math.nan
    row: dict[str, Any] = {
        "robot": robot.name,
        "law": task.law,
        "scenario": scenario.name,
        "measure": scenario.measure,
        "cf": task.cf,
        "cd": task.cd,
        "cg": task.cg,
        "estimates": "exact" if task.model_path is None else "identified",
        "nrmse": _finite(nrmse(real, ideal)) if ideal_moves else None,
        "max_tip_error_mm": _finite(max_tip_error_mm(real, ideal)),
        "drift_mm": _finite(drift),
        "stable": real.stable,
        "peak_force_n": float(np.linalg.norm(real.force, axis=1).max()),
        "step_us_median": _finite(step_med),
        "step_us_p95": _finite(step_p95),
        "realtime_factor": simulated / wall if wall > 0 else None,
        # the same per second of this process's CPU time: what a machine of its own would
        # show (wall time also counts the time other processes held the core)
        "realtime_factor_cpu": simulated / cpu if cpu > 0 else None,
        "joints": robot.nq,
        "force_frame": None if force is None else (force.frame or robot.tip_frame),
        "duration_s": scenario.duration_s,
        "peak_tip_displacement_mm": peak_tip_displacement_mm(real),
        "ideal_peak_tip_displacement_mm": peak_tip_displacement_mm(ideal),
        "ideal_within_limits": _within_limits(robot, ideal),
        "residual_speed_mm_s": _finite(residual),
        "ideal_residual_speed_mm_s": _finite(ideal_residual),
        "came_to_rest": (residual < REST_SPEED_MM_S) if settle and real.stable else None,
        "replay_matches_run": replay_same,
        "trip_time_s": real.trip_time_s,
        "trip_reason": real.trip_reason,
    }
    traces = None
    if task.keep_traces:
        tr, dr = _thin(real.t, 1e3 * np.linalg.norm(real.tip - real.tip[0], axis=1))
        ti, di = _thin(ideal.t, 1e3 * np.linalg.norm(ideal.tip - ideal.tip[0], axis=1))
        traces = {"t": tr, "tip_mm": dr, "t_ideal": ti, "ideal_tip_mm": di}
        if not real.stable:  # where it tripped, for a marker
            traces["trip"] = np.array([real.t[-1], dr[-1] if dr.size else 0.0])
    return row, traces


@cache
def _identified(name: str, path: str) -> Estimates:
    from ffn.ident import load_estimates

    return load_estimates(path, _robot(name))


def identify_one(name: str, folder: str) -> tuple[str, str, float]:
    """Identify one suite robot on its simulated arm (section 2.4, no noise) and save it.

    Returns the robot's name, the model file and the wall time [s].
    """
    from ffn.ident import identify, save_model

    robot = _robot(name)
    ident = identify(robot)
    path = save_model(Path(folder) / f"{name}.json", robot, ident.estimates())
    return name, str(path), float(ident.wall_s)


# -- the figures -------------------------------------------------------------------------


def _per_call_us(fn: Callable[[], object]) -> float:
    """Median time of one call of ``fn`` [us], less the timer's own median cost."""
    clock = time.perf_counter_ns
    for _ in range(FIGURE_CALLS):  # warm-up
        fn()
    ns = np.empty(FIGURE_CALLS)
    for i in range(FIGURE_CALLS):
        t0 = clock()
        fn()
        ns[i] = clock() - t0
    return float(max(np.median(ns) - _timer_cost_ns(), 0.0) / 1e3)


def measure_figures(robot_name: str, laws: Sequence[str] = (DEFAULT_LAW,)) -> Figures:
    """Each law's controller step against its Pinocchio floor, and the simulator's speed.

    As in benchmarks/bench_step.py: the floor is ``computeJointTorqueRegressor``, the
    Pinocchio call the gravity estimate of eq. (10) makes every step, timed in the same
    process on the same inputs; the simulator's speed is one controller period of
    SimulatedArm (four 0.25 ms servo steps with a push on).
    """
    robot = _robot(robot_name)
    n = robot.nq
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)  # chosen: inputs near home, as bench_step.py
    q = robot.home + rng.normal(0.0, 0.05, n)
    dq = rng.normal(0.0, 0.2, n)
    mon = rng.normal(0.0, 0.1, n)
    zero = np.zeros(n)
    floor = _per_call_us(lambda: pin.computeJointTorqueRegressor(model, data, q, zero, zero))
    steps = []
    for law in dict.fromkeys(laws):
        ctrl = _controller(robot, law, 1.0, 0.5, 0.0)  # chosen: the paper's third case
        steps.append((law, _per_call_us(partial(ctrl.step, q, dq, mon))))
    push = Push.create(10.0, (-1.0, 0.0, 0.0), 0.0, 0.01, 1e6, 0.01)  # on for the whole test
    arm = SimulatedArm(robot, force=push)
    arm.write_reference(robot.home)
    period = _per_call_us(arm.wait)
    return Figures(
        robot=robot.name,
        floor="computeJointTorqueRegressor",
        floor_us=floor,
        step_us=tuple(steps),
        servo_period_s=DEFAULT_SERVO_PERIOD_S,
        period_us=period,
        realtime_factor=1e6 * DEFAULT_CONTROLLER_PERIOD_S / period,
    )


# -- the suite ---------------------------------------------------------------------------


def _progress(done: int, total: int, label: str) -> None:
    width = 30  # chosen: fits an 80-column terminal with the label
    fill = round(width * done / total) if total else width
    print(
        f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} {label[:38]:38}",
        end="",
        file=sys.stderr,
        flush=True,
    )


def run_suite(
    *,
    quick: bool = False,
    robots: Sequence[str] | None = None,
    laws: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    jobs: int | None = None,
    keep_traces: bool = False,
    figures: bool = True,
    progress: bool = True,
    estimates: str = "exact",
    model_dir: Path | None = None,
) -> SuiteResult:
    """Run the suite; ``jobs`` worker processes (os.cpu_count() by default, 1: in-process).

    ``estimates="identified"`` first identifies every robot of the run on its simulated
    arm (ffn.ident, no noise), saves the models in ``model_dir`` (a temporary folder by
    default) and runs the laws on them; ``"exact"`` runs on the simulator's truth.
    """
    workers = (os.cpu_count() or 1) if jobs is None else jobs
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ParameterError(f"jobs must be a whole number >= 1, got {jobs!r}")
    if estimates not in ESTIMATES:
        raise ParameterError(f"unknown estimates {estimates!r}; known: {', '.join(ESTIMATES)}")
    tasks = plan(
        quick=quick, robots=robots, laws=laws, scenarios=scenarios, keep_traces=keep_traces
    )
    start, load_start = time.perf_counter(), _load()
    with contextlib.ExitStack() as stack:
        if estimates == "identified":
            if model_dir is None:
                folder = Path(stack.enter_context(tempfile.TemporaryDirectory()))
            else:
                folder = model_dir
                folder.mkdir(parents=True, exist_ok=True)
            names = list(dict.fromkeys(t.robot.name for t in tasks))
            jobs_ident = [(identify_one, (name, str(folder))) for name in names]
            models = {
                name: path
                for name, path, _ in _map(
                    jobs_ident, workers, progress, lambda r: f"identified {r[0]}"
                )
            }
            tasks = [dataclasses.replace(t, model_path=models[t.robot.name]) for t in tasks]
        results = _map([(run_one, (task,)) for task in tasks], workers, progress, _row_label)
    rows: list[dict[str, Any]] = [row for row, _ in results]
    traces = {
        (t.robot.name, t.law, t.scenario.name, t.cf, t.cd, t.cg): trace
        for t, (_, trace) in zip(tasks, results, strict=True)
        if trace is not None
    }
    order = {(t.robot.name, t.law, t.scenario.name): i for i, t in enumerate(_registry_order())}
    rows.sort(key=lambda r: (order.get((r["robot"], r["law"], r["scenario"]), 0), r["cf"], r["cd"]))
    laws_run = tuple(dict.fromkeys(t.law for t in tasks))
    fig = None
    if figures:
        six = [r for r in suite_robots() if r.six_axis]
        if not six:
            raise ConfigurationError("the suite registry names no six_axis robot for figures")
        fig = measure_figures(six[0].name, laws_run)
    wall = time.perf_counter() - start
    load_end = _load()
    load = None if load_start is None or load_end is None else (load_start, load_end)
    return SuiteResult(rows, fig, wall, workers, quick, laws_run, traces, load, estimates)


def _row_label(result: tuple[dict[str, Any], object]) -> str:
    row = result[0]
    return f"{row['robot']} {row['law']} {row['scenario']}"


def _map(
    calls: list[tuple[Callable[..., Any], tuple[Any, ...]]],
    workers: int,
    progress: bool,
    label: Callable[[Any], str],
) -> list[Any]:
    """Every ``fn(*args)`` of ``calls``, in order; in ``workers`` processes if more than 1."""
    out: list[Any] = [None] * len(calls)
    done = 0

    def report(result: Any) -> None:
        nonlocal done
        done += 1
        if progress:
            _progress(done, len(calls), label(result))

    if workers == 1:
        for i, (fn, args) in enumerate(calls):
            out[i] = fn(*args)
            report(out[i])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(fn, *args): i for i, (fn, args) in enumerate(calls)}
            try:
                for future in as_completed(futures):
                    out[futures[future]] = future.result()
                    report(out[futures[future]])
            except BaseException:  # a failed run (or Ctrl-C): drop the runs not started
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    if progress:
        print(file=sys.stderr)
    return out


def _load() -> float | None:
    """The machine's 1-minute load average, where the system reports one."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


def _registry_order() -> list[Task]:
    """Every (robot, law, scenario) of the registry, in reading order, for sorting rows."""
    return [
        Task(r, law, s, 1.0, 0.0, 0.0)
        for r in suite_robots()
        for law in sorted(LAWS, key=lambda name: name != "paper")
        for s in suite_scenarios()
    ]


# -- output ------------------------------------------------------------------------------


def _cell(x: object, fmt: str) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format(x, fmt)


def summary_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per law and scenario: how many runs were stable and within issue 4's bounds (Markdown).

    The bounds are the issue's for the faithful law: nrmse <= 0.05 (goal 0.02) and, with no
    force for 10 s, tip drift under 1 mm. A tripped run meets none of them.
    """
    lines = [
        "| law | scenario | runs | stable | nrmse <= 0.05 | nrmse <= 0.02 | worst nrmse "
        "| drift < 1 mm | worst drift [mm] | came to rest |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for law, scenario in dict.fromkeys((r["law"], r["scenario"]) for r in rows):
        sub = [r for r in rows if r["law"] == law and r["scenario"] == scenario]
        n, measure = len(sub), sub[0]["measure"]
        stable = [r for r in sub if r["stable"]]
        cells = [law, scenario, str(n), f"{len(stable)}/{n}"]
        if measure in ("fidelity", "settle"):
            values = [r["nrmse"] for r in stable if r["nrmse"] is not None]
            worst = f"{max(values):.3g}" if len(values) == n else "trips" if values else "-"
            cells += [
                f"{sum(v <= 0.05 for v in values)}/{n}",
                f"{sum(v <= 0.02 for v in values)}/{n}",
                worst,
            ]
        else:
            cells += ["-", "-", "-"]
        if measure == "drift":
            drifts = [r["drift_mm"] for r in stable if r["drift_mm"] is not None]
            cells += [
                f"{sum(d < 1.0 for d in drifts)}/{n}",
                f"{max(drifts):.2g}" if len(drifts) == n else "trips",
            ]
        else:
            cells += ["-", "-"]
        if measure == "settle":
            cells.append(f"{sum(bool(r['came_to_rest']) for r in stable)}/{n}")
        else:
            cells.append("-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def to_markdown(result: SuiteResult) -> str:
    """The suite as a Markdown table, with its figures below."""
    lines = [
        "| robot | law | scenario | (cf, cd, cg) | nrmse | tip err [mm] | drift [mm] | stable "
        "| at rest | peak F [N] | step med / p95 [us] | RT factor |",
        "|---|---|---|---|---:|---:|---:|---|---|---:|---:|---:|",
    ]
    for r in result.rows:
        stable = "yes" if r["stable"] else f"no: {r['trip_reason']} at {r['trip_time_s']:.3f} s"
        rest = r["came_to_rest"]
        rest_cell = (
            "-"
            if rest is None
            else f"{'yes' if rest else 'no'} ({_cell(r['residual_speed_mm_s'], '.2g')} mm/s)"
        )
        lines.append(
            f"| {r['robot']} | {r['law']} | {r['scenario']} | "
            f"({r['cf']:g}, {r['cd']:g}, {r['cg']:g}) | {_cell(r['nrmse'], '.3g')} | "
            f"{_cell(r['max_tip_error_mm'], '.3g')} | {_cell(r['drift_mm'], '.3g')} | "
            f"{stable} | {rest_cell} | {r['peak_force_n']:.0f} | "
            f"{_cell(r['step_us_median'], '.1f')} / {_cell(r['step_us_p95'], '.1f')} | "
            f"{_cell(r['realtime_factor'], '.1f')} |"
        )
    lines.append("")
    lines.extend(summary_lines(result.rows))
    if result.figures is not None:
        lines.append("")
        lines.extend(f"- {line}" for line in result.figures.lines())
    lines.append("")
    load = ""
    if result.load_average is not None:
        load = (
            f"; 1-minute load average {result.load_average[0]:.1f} at the start, "
            f"{result.load_average[1]:.1f} at the end, on {os.cpu_count()} cores"
        )
    lines.append(
        f"{len(result.rows)} runs in {result.wall_s:.1f} s on {result.jobs} worker(s); "
        f"laws {', '.join(result.laws)} (default law: {DEFAULT_LAW}); "
        f"{result.estimates} estimates{load}."
    )
    return "\n".join(lines) + "\n"


def compare(baseline: dict[str, Any], result: SuiteResult) -> str:
    """The rows of ``result`` beside the same rows of a saved ``--json`` document, as Markdown.

    Rows match on (robot, law, scenario, cf, cd, cg); rows found on one side only are
    listed as such. ParameterError if the document has no ``results`` list.
    """
    old_rows = baseline.get("results") if isinstance(baseline, dict) else None
    if not isinstance(old_rows, list):
        raise ParameterError("a baseline must be an `ffn bench --json` document with 'results'")

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        return (
            r.get("robot"),
            r.get("law"),
            r.get("scenario"),
            r.get("cf"),
            r.get("cd"),
            r.get("cg"),
        )

    old = {key(r): r for r in old_rows if isinstance(r, dict)}
    lines = [
        "| robot | law | scenario | (cf, cd, cg) | nrmse before / now | stable before / now "
        "| step med before / now [us] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        o = old.pop(key(r), None)
        if o is None:
            before = ("new", "new", "new")
        else:
            before = (
                _cell(o.get("nrmse"), ".3g"),
                _cell(o.get("stable"), ""),
                _cell(o.get("step_us_median"), ".1f"),
            )
        lines.append(
            f"| {r['robot']} | {r['law']} | {r['scenario']} | ({r['cf']:g}, {r['cd']:g}, "
            f"{r['cg']:g}) | {before[0]} / {_cell(r['nrmse'], '.3g')} | "
            f"{before[1]} / {_cell(r['stable'], '')} | "
            f"{before[2]} / {_cell(r['step_us_median'], '.1f')} |"
        )
    for k in old:
        lines.append(
            f"| {k[0]} | {k[1]} | {k[2]} | ({k[3]}, {k[4]}, {k[5]}) | only in baseline |||"
        )
    return "\n".join(lines) + "\n"


def plot_suite(result: SuiteResult, folder: Path) -> list[Path]:
    """One PNG per robot: tip travel against time, realised (solid) beside eq. (6) (dashed).

    A cross marks where a run tripped.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    robots = list(dict.fromkeys(key[0] for key in result.traces))
    order = [s.name for s in suite_scenarios()]
    sets = sorted({k[3:] for k in result.traces})
    colour = {c: f"C{i % 10}" for i, c in enumerate(sets)}  # one colour per (cf, cd, cg)
    for name in robots:
        keys = sorted(k for k in result.traces if k[0] == name)
        laws = [law for law in result.laws if any(k[1] == law for k in keys)]
        present = {k[2] for k in keys}
        scenarios = [s for s in order if s in present] + sorted(present - set(order))
        fig, axes = plt.subplots(
            len(scenarios),
            len(laws),
            figsize=(5.5 * len(laws), 2.8 * len(scenarios)),
            squeeze=False,
            constrained_layout=True,
        )
        for i, scenario in enumerate(scenarios):
            for j, law in enumerate(laws):
                ax = axes[i][j]
                for key in (k for k in keys if k[1] == law and k[2] == scenario):
                    tr = result.traces[key]
                    label = f"({key[3]:g}, {key[4]:g}, {key[5]:g})"
                    c = colour[key[3:]]
                    ax.plot(tr["t"], tr["tip_mm"], color=c, label=label)
                    ax.plot(tr["t_ideal"], tr["ideal_tip_mm"], "--", color=c)
                    if "trip" in tr:
                        ax.plot(*tr["trip"], "x", color=c, markersize=8)
                ax.set_title(f"{name}, law {law}, {scenario}", fontsize=9)
                ax.set_xlabel("time [s]")
                ax.set_ylabel("tip travel [mm]")
                ax.grid(alpha=0.3)
                ax.legend(
                    fontsize=7, title="(cf, cd, cg); dashed: eq. (6); x: trip", title_fontsize=7
                )
        path = folder / f"bench_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
