"""A forcefree run in simulation: build the simulated arm and the law, then the one loop.

:func:`run_forcefree` is a convenience: it builds a :class:`~ffn.sim.arm.SimulatedArm` and a
law, and hands both to :func:`ffn.runtime.run`, the only closed loop there is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ffn._validate import scalar
from ffn.control.law import Law
from ffn.control.registry import DEFAULT_LAW, law_class, make_law
from ffn.records import Estimates, Trajectory
from ffn.robot import Robot
from ffn.runtime import FORCEFREE, POSITION, Guard, ModeController, Observer, run
from ffn.sim.arm import SimulatedArm
from ffn.sim.forces import ForceSource, Shifted
from ffn.sim.truth import true_estimates
from ffn.timing import Timing

__all__ = ["run_forcefree", "run_on_arm", "simulated_law"]


def simulated_law(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    law: str = DEFAULT_LAW,
    estimates: Estimates | None = None,
    servo: str = "ppi",
    timing: Timing | None = None,
    external_torque: Callable[[], np.ndarray] | None = None,
    tuning: Mapping[str, Any] | None = None,
) -> Law:
    """The law :func:`run_forcefree` runs on ``robot``, fresh.

    Exact estimates for the named servo when ``estimates`` is None; the robot's model for a
    law that needs one; ``external_torque`` (the simulator's oracle) for an oracle law only.
    ``tuning`` holds the law's own constructor arguments.
    """
    est = true_estimates(robot, servo=servo) if estimates is None else estimates
    needs = law_class(law).needs
    return make_law(
        law,
        robot.servo,
        est,
        cf=cf,
        cd=cd,
        cg=cg,
        timing=timing,
        model=robot.model if needs == "model" else None,
        external_torque=external_torque if needs == "oracle" else None,
        **dict(tuning or {}),
    )


def run_forcefree(
    robot: Robot,
    *,
    cf: float,
    cd: float,
    cg: float,
    duration_s: float,
    force: ForceSource | None = None,
    servo: str = "ppi",
    law: str = DEFAULT_LAW,
    estimates: Estimates | None = None,
    timing: Timing | None = None,
    monitor_noise: float = 0.0,
    monitor_filter_s: float = 0.0,
    seed: int = 0,
    observers: Sequence[Observer] = (),
    guard: Guard | None = None,
    tuning: Mapping[str, Any] | None = None,
    preroll_s: float = 0.0,
    wrap: Callable[[Law], Law] | None = None,
) -> Trajectory:
    """Run the forcefree law on a simulated arm from rest at home, and record it.

    Args:
        robot: the arm.
        cf: inertia coefficient of eq. (6), > 0.
        cd: friction coefficient of eq. (6), >= 0.
        cg: gravity coefficient of eq. (6), >= 0.
        duration_s: simulated time [s].
        force: the external force, or None.
        servo: the simulated servo, ``"ppi"`` or ``"ideal"``.
        law: the law's registry name.
        estimates: what the law runs on; the simulator's exact values when None.
        timing: periods and monitor sampling, shared by the arm and the law.
        monitor_noise: monitor noise, standard deviation [monitor unit].
        monitor_filter_s: first-order filter on the monitor [s].
        seed: noise seed.
        observers: see each sample as it is recorded (:class:`ffn.runtime.Sample`).
        guard: the rules between law and arm (default: the arm's own trips).
        tuning: the law's own constructor arguments.
        preroll_s: seconds of position mode (holding home, the law watching) before
            forcefree mode begins; the force and the record start with forcefree mode
            (:class:`ffn.runtime.ModeController`: how a cell enters forcefree mode).
        wrap: what the law runs behind, given the law (a cell's layer, such as
            ``lambda law: ffn.runtime.RestHold(law, robot)``); None: the law alone.

    """
    timing = Timing() if timing is None else timing
    preroll = scalar("preroll_s", preroll_s, nonnegative=True)
    arm = SimulatedArm(
        robot,
        timing=timing,
        servo=servo,
        force=force if force is None or preroll == 0.0 else Shifted(force, preroll),
        monitor_noise=monitor_noise,
        monitor_filter_s=monitor_filter_s,
        seed=seed,
    )
    controller = simulated_law(
        robot,
        cf=cf,
        cd=cd,
        cg=cg,
        law=law,
        estimates=estimates,
        servo=servo,
        timing=timing,
        external_torque=arm.exact_external_torque,
        tuning=tuning,
    )
    if wrap is not None:
        controller = wrap(controller)
    return run_on_arm(
        arm, controller, duration_s, preroll_s=preroll, guard=guard, observers=observers
    )


def run_on_arm(
    arm: SimulatedArm,
    law: Law,
    duration_s: float,
    *,
    preroll_s: float = 0.0,
    guard: Guard | None = None,
    observers: Sequence[Observer] = (),
) -> Trajectory:
    """Run ``law`` on a simulated ``arm`` (its force already shifted by ``preroll_s``).

    With a pre-roll, the run starts in position mode holding the arm's posture while the
    law watches, switches to forcefree at ``preroll_s``, and the record starts there.
    """
    preroll = scalar("preroll_s", preroll_s, nonnegative=True)
    if preroll == 0.0:
        return run(
            arm,
            law,
            duration_s=duration_s,
            kinematics=arm.robot,
            guard=guard,
            observers=observers,
            force_probe=arm.force_now,
        )
    modes = ModeController(law, [(0.0, POSITION), (preroll, FORCEFREE)])
    whole = run(
        arm,
        modes,
        duration_s=scalar("duration_s", duration_s, positive=True) + preroll,
        kinematics=arm.robot,
        guard=guard,
        observers=observers,
        force_probe=arm.force_now,
    )
    return whole.after(preroll)
