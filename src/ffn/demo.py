"""The paper's section 3.3 experiment: a push at the tip, three coefficient sets.

Each case runs the law on the simulated arm and integrates the ideal eq. (6) under the same
force; the fidelity of the realised motion is measured against that ideal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ffn.control.registry import DEFAULT_LAW
from ffn.metrics import max_tip_error_mm, nrmse, peak_tip_displacement_mm
from ffn.records import ArmModel, Estimates, Trajectory
from ffn.robot import Robot
from ffn.runtime import Observer
from ffn.sim.forces import Push
from ffn.sim.ideal import run_ideal
from ffn.sim.run import run_forcefree, simulated_law
from ffn.timing import Timing

__all__ = [
    "PAPER_CASES",
    "CaseResult",
    "DemoResult",
    "demo_push",
    "realised_cf",
    "run_demo",
    "run_demo_on_profile",
]

#: (cf, cd, cg) of the paper's Fig. 6 (section 3.3).
PAPER_CASES: tuple[tuple[float, float, float], ...] = (
    (0.5, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (1.0, 0.5, 0.0),
)

#: Demo timing [s]. Chosen: the push starts after 50 ms at rest, rises in 20 ms, holds
#: 10 ms and releases in 20 ms, like a brisk shove of a hand (an impulse of 3 N s at
#: 100 N); with no friction or gravity (cd = cg = 0) the arm then coasts, and 0.6 s keeps
#: the ideal motion at cf = 0.5 inside the joint range (docs/demo.md explains the choice).
PUSH_START_S = 0.05
PUSH_RISE_S = 0.02
PUSH_HOLD_S = 0.01
PUSH_RELEASE_S = 0.02
DEMO_DURATION_S = 0.6


def demo_push(robot: Robot) -> Push:
    """The demo's push: the robot's demo peak force at its tip, along -x (section 3.3)."""
    return Push.create(
        robot.demo_push_n, (-1.0, 0.0, 0.0), PUSH_START_S, PUSH_RISE_S, PUSH_HOLD_S, PUSH_RELEASE_S
    )


def realised_cf(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    law: str = DEFAULT_LAW,
    estimates: Estimates | None = None,
    servo: str = "ppi",
    timing: Timing | None = None,
    tuning: Mapping[str, Any] | None = None,
) -> float:
    """The cf that ``law`` realises on ``robot`` when asked for ``cf`` (its ``cf_realised``).

    The model-free law bounds its inertia scaling (cf >= ``MODEL_FREE_MIN_CF``) and warns
    when asked for less (Python shows one warning once, so a run of the same law does not
    repeat it).
    """
    zero = np.zeros(robot.nq)  # an oracle law's torque: the law is built, never stepped
    built = simulated_law(
        robot,
        cf=cf,
        cd=cd,
        cg=cg,
        law=law,
        estimates=estimates,
        servo=servo,
        timing=timing,
        external_torque=lambda: zero,
        tuning=tuning,
    )
    return float(built.cf_realised)


@dataclass(frozen=True, eq=False)
class CaseResult:
    """One coefficient set: the realised and ideal motions and their fidelity.

    ``cf_realised`` is the cf the law realised (cf, unless a bound of the law acted).
    """

    cf: float
    cd: float
    cg: float
    realised: Trajectory
    ideal: Trajectory
    nrmse: float
    max_tip_error_mm: float
    peak_tip_displacement_mm: float
    ideal_peak_tip_displacement_mm: float
    exact: CaseResult | None = None
    cf_realised: float | None = None

    @property
    def stable(self) -> bool:
        """False if the run tripped."""
        return self.realised.stable

    def as_dict(self) -> dict[str, object]:
        """The JSON record of this case."""
        return {
            "cf": self.cf,
            "cd": self.cd,
            "cg": self.cg,
            "cf_realised": self.cf_realised,
            "nrmse": _finite(self.nrmse),
            "max_tip_error_mm": _finite(self.max_tip_error_mm),
            "peak_tip_displacement_mm": _finite(self.peak_tip_displacement_mm),
            "ideal_peak_tip_displacement_mm": _finite(self.ideal_peak_tip_displacement_mm),
            "stable": self.stable,
            "trip_time_s": self.realised.trip_time_s,
            "trip_reason": self.realised.trip_reason,
            **({} if self.exact is None else {"exact": self.exact.fidelity()}),
        }

    def fidelity(self) -> dict[str, object]:
        """The fidelity figures alone (for the same case run on other estimates)."""
        return {
            "nrmse": _finite(self.nrmse),
            "max_tip_error_mm": _finite(self.max_tip_error_mm),
            "stable": self.stable,
        }


@dataclass(frozen=True, eq=False)
class DemoResult:
    """All cases of one demo run."""

    robot: str
    servo: str
    law: str
    estimates: str
    push: Push
    cases: list[CaseResult]
    servo_profile: str = "matched"

    def as_dict(self) -> dict[str, object]:
        """The JSON document of the demo."""
        return {
            "robot": self.robot,
            "servo": self.servo,
            "servo_profile": self.servo_profile,
            "law": self.law,
            "estimates": self.estimates,
            "push_peak_n": self.push.peak_n,
            "cases": [c.as_dict() for c in self.cases],
        }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def run_demo(
    robot: Robot,
    *,
    servo: str = "ppi",
    law: str = DEFAULT_LAW,
    cases: tuple[tuple[float, float, float], ...] = PAPER_CASES,
    duration_s: float = DEMO_DURATION_S,
    estimates: Estimates | None = None,
    timing: Timing | None = None,
    progress: Callable[[int, int, CaseResult], None] | None = None,
    estimates_label: str | None = None,
    compare_exact: bool = False,
    follow: Callable[[int, Trajectory], Observer | None] | None = None,
    tuning: Mapping[str, Any] | None = None,
) -> DemoResult:
    """Run the section 3.3 experiment on ``robot``; exact estimates unless given.

    With ``compare_exact`` (and given estimates) each case also runs on the exact estimates,
    so that the cost of identification error shows beside it (``CaseResult.exact``).
    ``follow(i, ideal)``, if given, returns an observer for case ``i``'s run (a live
    viewer's, :class:`ffn.runtime.Sample` each period), given that case's ideal eq. (6)
    motion. ``tuning`` holds the law's own constructor arguments (e.g. ``dynamics=`` for
    ``law="faithful-identified"``).
    """
    push = demo_push(robot)
    results = []
    for i, (cf, cd, cg) in enumerate(cases):
        common: dict[str, Any] = {
            "cf": cf,
            "cd": cd,
            "cg": cg,
            "duration_s": duration_s,
            "force": push,
            "timing": timing,
        }
        ideal = run_ideal(robot, **common)

        run = {"servo": servo, "law": law, "tuning": tuning, **common}
        exact_case = None
        if compare_exact and estimates is not None:
            exact_case = _case(robot, ideal, None, run, None)
        observer = None if follow is None else follow(i, ideal)
        observers = () if observer is None else (observer,)
        case = _case(robot, ideal, estimates, {**run, "observers": observers}, exact_case)
        results.append(case)
        if progress is not None:
            progress(i + 1, len(cases), case)
    label = estimates_label or ("exact" if estimates is None else "given")
    return DemoResult(robot.name, servo, law, label, push, results)


def _case(
    robot: Robot,
    ideal: Trajectory,
    estimates: Estimates | None,
    run: dict[str, Any],
    exact: CaseResult | None,
) -> CaseResult:
    real = run_forcefree(robot, estimates=estimates, **run)
    realised = realised_cf(
        robot,
        cf=run["cf"],
        cd=run["cd"],
        cg=run["cg"],
        law=run["law"],
        estimates=estimates,
        servo=run["servo"],
        timing=run["timing"],
        tuning=run["tuning"],
    )
    return _measured((run["cf"], run["cd"], run["cg"]), real, ideal, exact, realised)


def run_demo_on_profile(
    robot: Robot,
    profile: str,
    model: ArmModel,
    *,
    law: str = DEFAULT_LAW,
    exact: ArmModel | None = None,
    cases: tuple[tuple[float, float, float], ...] = PAPER_CASES,
    duration_s: float = DEMO_DURATION_S,
    estimates_label: str = "identified",
    progress: Callable[[int, int, CaseResult], None] | None = None,
    follow: Callable[[int, Trajectory], Observer | None] | None = None,
) -> DemoResult:
    """The section 3.3 experiment on an arm of a truth profile (ffn.sim.profiles).

    The law is built from ``model`` alone (``from_identification``: what commissioning and
    identification measured on that arm), runs after ``PREROLL_S`` of position mode, as a
    cell enters forcefree mode, and is measured against eq. (6) with the arm's true
    friction. ``exact``: the same cases once more on that model (the profile's own friction
    and gravity, :func:`ffn.sim.profiles.profile_estimates`), beside each case.
    """
    from ffn.bench.profile_runs import PREROLL_S
    from ffn.control import from_identification
    from ffn.sim.forces import Shifted
    from ffn.sim.profiles import build_arm, truth_friction
    from ffn.sim.run import run_on_arm

    push = demo_push(robot)
    arm_force = Shifted(push, PREROLL_S)

    def case(
        cf: float, cd: float, cg: float, on: ArmModel, ideal: Trajectory, i: int | None
    ) -> tuple[Trajectory, float]:
        built = from_identification(on, cf=cf, cd=cd, cg=cg, law=law)
        observer = None if follow is None or i is None else follow(i, ideal)
        real = run_on_arm(
            build_arm(robot, profile, force=arm_force),
            built,
            duration_s,
            preroll_s=PREROLL_S,
            observers=() if observer is None else (observer,),
        )
        return real, getattr(built, "cf_realised", cf)

    results = []
    for i, (cf, cd, cg) in enumerate(cases):
        friction = truth_friction(robot, profile)
        ideal = run_ideal(
            robot, cf=cf, cd=cd, cg=cg, duration_s=duration_s, force=push, friction=friction
        )
        exact_case = None
        if exact is not None:
            real, realised = case(cf, cd, cg, exact, ideal, None)
            exact_case = _measured((cf, cd, cg), real, ideal, None, realised)
        real, realised = case(cf, cd, cg, model, ideal, i)
        result = _measured((cf, cd, cg), real, ideal, exact_case, realised)
        results.append(result)
        if progress is not None:
            progress(i + 1, len(cases), result)
    return DemoResult(robot.name, "ppi", law, estimates_label, push, results, profile)


def _measured(
    coefficients: tuple[float, float, float],
    real: Trajectory,
    ideal: Trajectory,
    exact: CaseResult | None,
    realised: float,
) -> CaseResult:
    """One case's record: the fidelity of ``real`` against ``ideal``."""
    return CaseResult(
        *coefficients,
        real,
        ideal,
        nrmse(real, ideal),
        max_tip_error_mm(real, ideal),
        peak_tip_displacement_mm(real),
        peak_tip_displacement_mm(ideal),
        exact,
        realised,
    )
