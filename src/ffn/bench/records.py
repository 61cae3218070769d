"""The suite's records: what runs (robots, scenarios, their forces, tasks) and what came out.

Every record is a frozen dataclass read by attribute. JSON is written from them in one
place each: :meth:`Row.as_dict`, :meth:`Figures.as_dict` and :meth:`SuiteResult.as_dict`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

import numpy as np

from ffn._validate import frozen, scalar
from ffn.control import DEFAULT_LAW
from ffn.demo import PUSH_HOLD_S, PUSH_RELEASE_S, PUSH_RISE_S, PUSH_START_S
from ffn.errors import ParameterError
from ffn.robot import Robot
from ffn.runtime.safety_cases import SafetyFigures
from ffn.sim import ForceSource, Push
from ffn.timing import DEFAULT_CONTROLLER_PERIOD_S

if TYPE_CHECKING:
    from ffn.bench.suite import SafetyScenario

__all__ = [
    "ESTIMATES",
    "BenchRobot",
    "Figures",
    "ForceSpec",
    "Measure",
    "PushSpec",
    "Row",
    "RowKey",
    "Scenario",
    "SuiteResult",
    "Task",
    "Trace",
]

#: What the laws run on: the simulator's truth, or a model identified on the simulated arm.
ESTIMATES = ("exact", "identified")

Measure = Literal["fidelity", "drift", "settle", "safety"]
Where = Literal["tip", "middle"]
#: A row's identity: (robot, law, scenario, cf, cd, cg).
RowKey = tuple[str, str, str, float, float, float]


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


@runtime_checkable
class ForceSpec(Protocol):
    """A scenario's force, as data: it builds the force source for one robot of the suite."""

    def build(self, robot: Robot, bench: BenchRobot) -> ForceSource:
        """The force source acting on ``robot`` (``bench`` names its suite frames)."""
        ...


@dataclass(frozen=True)
class PushSpec:
    """A hand's push (:class:`ffn.sim.Push`) at the tip or a middle link; the demo's by default.

    The default profile is the demo's (ffn.demo: start, rise, hold and release of a brisk
    shove, section 3.3) along -x, the direction of the paper's Fig. 6 push.

    Attributes:
        where: ``"tip"`` (the robot's tip frame) or ``"middle"`` (the suite robot's
            ``middle_frame``).
        peak_n: peak force [N]; None: the robot's own demo push (``demo_push_n`` of its
            robot.toml).
        direction: direction in the world frame [-], normalised when built.
        start_s: when the rise starts [s].
        rise_s: rise time [s].
        hold_s: time at the peak [s].
        release_s: release time [s].

    """

    where: Where = "tip"
    peak_n: float | None = None
    direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)
    start_s: float = PUSH_START_S
    rise_s: float = PUSH_RISE_S
    hold_s: float = PUSH_HOLD_S
    release_s: float = PUSH_RELEASE_S

    def __post_init__(self) -> None:
        """Refuse a push that cannot be built: an unknown place, a bad profile."""
        if self.where not in ("tip", "middle"):
            raise ParameterError(f"push where must be 'tip' or 'middle', got {self.where!r}")
        if self.peak_n is not None:
            scalar("peak_n", self.peak_n, nonnegative=True)
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not d.any():
            raise ParameterError(f"direction must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", (float(d[0]), float(d[1]), float(d[2])))
        scalar("start_s", self.start_s, nonnegative=True)
        scalar("rise_s", self.rise_s, positive=True)
        scalar("hold_s", self.hold_s, nonnegative=True)
        scalar("release_s", self.release_s, positive=True)

    def build(self, robot: Robot, bench: BenchRobot) -> Push:
        """The push on ``robot``; ParameterError naming the frames if the frame is unknown."""
        frame = None if self.where == "tip" else bench.middle_frame
        if frame is not None:
            robot.frame_id(frame)
        return Push.create(
            robot.demo_push_n if self.peak_n is None else self.peak_n,
            self.direction,
            self.start_s,
            self.rise_s,
            self.hold_s,
            self.release_s,
            frame=frame,
        )


@dataclass(frozen=True)
class Scenario:
    """One scenario: what force acts, for how long, and what is measured.

    Attributes:
        name: short name, used in the tables and ``--json``.
        force: the force, as a record (:class:`PushSpec`, or any :class:`ForceSpec`), or
            None for no force.
        duration_s: simulated time [s].
        coefficients: the (cf, cd, cg) sets it runs.
        measure: ``"fidelity"`` (nrmse against eq. (6)), ``"drift"`` (tip travel with no
            force) or ``"settle"`` (fidelity, and whether the arm came to rest at the end).
        quick: whether ``--quick`` runs it.
        description: one line for people.

    """

    name: str
    force: ForceSpec | None
    duration_s: float
    coefficients: tuple[tuple[float, float, float], ...]
    measure: Measure
    quick: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        """Refuse a record that cannot run."""
        if self.force is not None and not isinstance(self.force, ForceSpec):
            raise ParameterError(
                f"scenario {self.name!r}: force must be a force record such as PushSpec, "
                f"or None, got {self.force!r}"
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
        if (self.force is None) != (self.measure == "drift"):
            raise ParameterError(
                f"scenario {self.name!r}: a drift scenario has no force and only it "
                f"(force={self.force!r}, measure={self.measure!r})"
            )


@dataclass(frozen=True)
class Task:
    """One run of the suite: a robot, a law, a coefficient set and a scenario.

    Attributes:
        robot: the suite robot.
        law: the law's registry name.
        scenario: what acts and what is measured (a safety scenario: what it runs).
        cf: force coefficient of eq. (6) [-].
        cd: friction coefficient of eq. (6) [-].
        cg: gravity coefficient of eq. (6) [-].
        keep_traces: whether the run returns thinned tip traces for the plots.
        model_path: an identified model (ffn.ident.save_model); None: exact estimates.
        servo_profile: the truth profile the arm runs (ffn.sim.profiles; ``"matched"``:
            the law's own model).
        draw_seed: a ``"random"`` profile's seed, else None.
        rest_hold: run the law behind the cell's rest hold (:class:`~ffn.runtime.RestHold`).

    """

    robot: BenchRobot
    law: str
    scenario: Scenario | SafetyScenario
    cf: float
    cd: float
    cg: float
    keep_traces: bool = False
    model_path: str | None = None
    servo_profile: str = "matched"
    draw_seed: int | None = None
    rest_hold: bool = False


@dataclass(frozen=True)
class Row:
    """The measures of one run (docs/bench.md describes each); None: not measured or not finite.

    Attributes:
        robot: the robot's name.
        law: the law's registry name.
        scenario: the scenario's name.
        measure: the scenario's measure.
        cf: force coefficient of eq. (6) [-].
        cd: friction coefficient of eq. (6) [-].
        cg: gravity coefficient of eq. (6) [-].
        estimates: ``"exact"`` or ``"identified"``.
        nrmse: worst joint's normalised RMS error against eq. (6) [-] (None when the ideal
            arm does not move or the run tripped).
        max_tip_error_mm: worst tip distance from eq. (6) [mm].
        drift_mm: largest tip travel with no force [mm] (drift scenarios only).
        stable: False when the run tripped.
        peak_force_n: largest external force [N].
        step_us_median: median controller step, replayed [us].
        step_us_p95: 95th percentile of the controller step, replayed [us].
        realtime_factor: simulated time per wall second [-].
        realtime_factor_cpu: simulated time per second of this process's CPU [-].
        joints: the robot's joint count.
        force_frame: where the force acts, or None without a force.
        duration_s: simulated time asked for [s].
        peak_tip_displacement_mm: largest tip travel of the run [mm].
        ideal_peak_tip_displacement_mm: the same for eq. (6) [mm].
        ideal_within_limits: whether eq. (6) stayed in the joint range (None: no twin).
        residual_speed_mm_s: final tip speed (settle scenarios) [mm/s].
        ideal_residual_speed_mm_s: the same for eq. (6) [mm/s].
        came_to_rest: residual speed below the rest threshold (settle scenarios).
        replay_matches_run: whether the timed replay wrote the run's commands (None: none).
        trip_time_s: when the run tripped [s], or None.
        trip_reason: the rule, joint, value and limit that tripped, or "".
        cf_realised: the cf the law realised (cf, unless a bound of the law acted, as the
            model-free law's cf >= MODEL_FREE_MIN_CF), or None if not known.
        safety: a safety scenario's figures, written into the row's JSON as keys of their
            own (``reference_outside_limits``, ``events``, ...); None for other rows.
        servo_profile: the truth profile the arm ran.
        draw_seed: a random profile's seed, else None.
        worst_joint: the joint (1-based) whose error sets ``nrmse``, or None.
        loaded_nrmse: the nrmse over the joints the push loads by at least their Coulomb
            friction (ffn.metrics.loaded_nrmse), or None.
        unloaded_joints: the joints (1-based) that eq. (6) moves but the push loads less.
        nrmse_at_cf_realised: ``nrmse`` against eq. (6) at ``cf_realised`` (None where it
            is cf, the run tripped or eq. (6) does not move): the inertia the law gives.
        rest_hold: whether the law ran behind the cell's rest hold (ffn.runtime.RestHold).

    """

    robot: str
    law: str
    scenario: str
    measure: Measure
    cf: float
    cd: float
    cg: float
    estimates: str
    nrmse: float | None
    max_tip_error_mm: float | None
    drift_mm: float | None
    stable: bool
    peak_force_n: float
    step_us_median: float | None
    step_us_p95: float | None
    realtime_factor: float | None
    realtime_factor_cpu: float | None
    joints: int
    force_frame: str | None
    duration_s: float
    peak_tip_displacement_mm: float
    ideal_peak_tip_displacement_mm: float
    ideal_within_limits: bool | None
    residual_speed_mm_s: float | None
    ideal_residual_speed_mm_s: float | None
    came_to_rest: bool | None
    replay_matches_run: bool | None
    trip_time_s: float | None
    trip_reason: str
    cf_realised: float | None = None
    safety: SafetyFigures | None = None
    servo_profile: str = "matched"
    draw_seed: int | None = None
    worst_joint: int | None = None
    loaded_nrmse: float | None = None
    unloaded_joints: tuple[int, ...] = ()
    nrmse_at_cf_realised: float | None = None
    rest_hold: bool = False

    @property
    def key(self) -> RowKey:
        """(robot, law, scenario, cf, cd, cg): what a saved run's row is matched on."""
        return (self.robot, self.law, self.scenario, self.cf, self.cd, self.cg)

    @property
    def truth(self) -> tuple[str, int | None]:
        """(servo profile, draw seed): the truth the row ran on."""
        return (self.servo_profile, self.draw_seed)

    def as_dict(self) -> dict[str, object]:
        """The JSON row: one key per attribute, in their order (a safety row's figures last)."""
        out: dict[str, object] = {
            f.name: getattr(self, f.name) for f in fields(self) if f.name != "safety"
        }
        if self.safety is not None:
            out.update(self.safety.as_dict())
        return out


@dataclass(frozen=True, eq=False)
class Trace:
    """Thinned tip travel of one run and of eq. (6), for the plots.

    Attributes:
        t: times of the run [s].
        tip_mm: tip distance from its start [mm].
        t_ideal: times of eq. (6) [s].
        ideal_tip_mm: eq. (6)'s tip distance from its start [mm].
        trip: (time [s], tip travel [mm]) where the run tripped, or None.

    """

    t: np.ndarray
    tip_mm: np.ndarray
    t_ideal: np.ndarray
    ideal_tip_mm: np.ndarray
    trip: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        """Freeze the arrays."""
        for name in ("t", "tip_mm", "t_ideal", "ideal_tip_mm"):
            frozen(getattr(self, name))


@dataclass(frozen=True)
class Figures:
    """The suite's headline figures, measured in the main process after the runs.

    Every time is a median or a 99th percentile over single timed calls, less the timer's
    own cost; the floor, each law's step and each backend's period are timed in turns
    (rounds), so that the machine's load falls on all of them alike.

    Attributes:
        robot: the 6-axis arm they were measured on.
        floor: the Pinocchio call a step needs (the gravity estimate's regressor).
        floor_us: its median time [us].
        floor_p99_us: its 99th percentile [us].
        step_us: median controller step per law [us], in the order the laws ran.
        step_p99_us: 99th percentile of the step per law [us], in the same order.
        servo_period_s: the simulator's servo period [s].
        backends: per physics backend (``"pinocchio"``, ``"mujoco"``), the median and 99th
            percentile wall time of one simulated controller period, push on [us].
        rounds: how many turns the timings were taken in.
        calls: timed calls per operation, over all rounds.

    """

    robot: str
    floor: str
    floor_us: float
    floor_p99_us: float
    step_us: tuple[tuple[str, float], ...]
    step_p99_us: tuple[tuple[str, float], ...]
    servo_period_s: float
    backends: tuple[tuple[str, float, float], ...]
    rounds: int = 1
    calls: int = 0

    @property
    def period_us(self) -> float:
        """Median wall time of one simulated controller period, first backend [us]."""
        return self.backends[0][1]

    @property
    def realtime_factor(self) -> float:
        """Controller period / :attr:`period_us` (goal: 10 or more, 50 better)."""
        return 1e6 * DEFAULT_CONTROLLER_PERIOD_S / self.period_us

    def as_dict(self) -> dict[str, object]:
        """The JSON record."""
        p99 = dict(self.step_p99_us)
        period_us = 1e6 * DEFAULT_CONTROLLER_PERIOD_S
        return {
            "robot": self.robot,
            "floor": self.floor,
            "floor_us": self.floor_us,
            "floor_p99_us": self.floor_p99_us,
            "steps": [
                {
                    "law": law,
                    "step_us": us,
                    "step_p99_us": p99[law],
                    "ratio_to_floor": us / self.floor_us,
                    "ratio_to_floor_p99": p99[law] / self.floor_p99_us,
                }
                for law, us in self.step_us
            ],
            "servo_period_s": self.servo_period_s,
            "period_us": self.period_us,
            "realtime_factor": self.realtime_factor,
            "backends": [
                {
                    "backend": name,
                    "period_us": med,
                    "period_p99_us": tail,
                    "realtime_factor": period_us / med,
                }
                for name, med, tail in self.backends
            ],
            "rounds": self.rounds,
            "calls": self.calls,
        }

    def lines(self) -> list[str]:
        """One line per law's step, one per simulator backend, for people."""
        p99 = dict(self.step_p99_us)
        out = [
            f"controller step, law {law} on {self.robot}: median {us:.2f} us against "
            f"{self.floor_us:.2f} us for {self.floor}: {us / self.floor_us:.1f}x (goal <= 3x); "
            f"p99 {p99[law]:.2f} us against {self.floor_p99_us:.2f} us: "
            f"{p99[law] / self.floor_p99_us:.1f}x (goal <= 5x)"
            for law, us in self.step_us
        ]
        period_us = 1e6 * DEFAULT_CONTROLLER_PERIOD_S
        out.extend(
            f"simulator ({name}) on {self.robot} at a {1e3 * self.servo_period_s:g} ms servo "
            f"period: {med:.0f} us per simulated {period_us / 1e3:g} ms (p99 {tail:.0f} us), "
            f"{period_us / med:.1f}x real time (goal >= 10x, 50x)"
            for name, med, tail in self.backends
        )
        return out


@dataclass(frozen=True)
class SuiteResult:
    """Every row of a suite run, with its figures and timing.

    Attributes:
        rows: one per run, in the registry's order.
        figures: the headline figures, or None if not measured.
        wall_s: wall time of the whole suite [s].
        jobs: worker processes.
        quick: whether it was the ``--quick`` suite.
        laws: the laws run, in order.
        traces: thinned tip traces by row key, when asked for.
        load_average: the machine's 1-minute load average at the start and the end.
        estimates: ``"exact"`` or ``"identified"``.
        rest_hold: whether the laws ran behind the cell's rest hold (ffn.runtime.RestHold).

    """

    rows: tuple[Row, ...]
    figures: Figures | None
    wall_s: float
    jobs: int
    quick: bool
    laws: tuple[str, ...]
    traces: Mapping[RowKey, Trace] = field(default_factory=dict)
    load_average: tuple[float, float] | None = None
    estimates: str = "exact"
    rest_hold: bool = False

    def as_dict(self) -> dict[str, object]:
        """The ``--json`` document."""
        return {
            "suite": "quick" if self.quick else "full",
            "laws": list(self.laws),
            "default_law": DEFAULT_LAW,
            "estimates": self.estimates,
            "rest_hold": self.rest_hold,
            "jobs": self.jobs,
            "wall_s": self.wall_s,
            "cpu_count": os.cpu_count(),
            "load_average_1min": None if self.load_average is None else list(self.load_average),
            "figures": None if self.figures is None else self.figures.as_dict(),
            "results": [row.as_dict() for row in self.rows],
        }
