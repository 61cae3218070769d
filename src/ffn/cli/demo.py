"""``ffn demo``: the paper's section 3.3 experiment, its table, plots, page and live view."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from ffn.cli._shared import _stage_progress
from ffn.errors import ParameterError
from ffn.files import atomic_write_text
from ffn.files import check_outputs as _check_outputs
from ffn.progress import ProgressBar

if TYPE_CHECKING:
    from ffn.demo import DemoResult
    from ffn.records import Estimates
    from ffn.robot import Robot
    from ffn.viz.live import LiveView
    from ffn.viz.scene import ReplayRun


def _demo(args: argparse.Namespace) -> int:
    from ffn.robot import load_robot

    _check_outputs(args, files=("json", "html", "save"), folders=() if args.no_plots else ("out",))
    robot = load_robot(args.robot)
    start = time.perf_counter()

    cases_bar = ProgressBar("cases")

    def progress(i: int, n: int, case: object) -> None:
        cases_bar.update(i, n)  # closes itself after the last case

    live = _start_live(robot, args.speed) if args.live else None

    def show(i: int, n: int, case: object) -> None:
        progress(i, n, case)
        if live is not None:  # the run was shown as it ran: add its paths
            from ffn.viz.replay import case_run

            live.scene.add_paths(live.vis, i - 1, case_run(case))

    try:
        if args.servo_profile != "matched":
            result = _demo_on_profile(args, robot, show, live)
        else:
            result = _demo_matched(args, robot, show, live)
    except BaseException:
        cases_bar.close()
        if live is not None:
            live.close()
        raise
    return _finish(args, robot, result, live, start)


def _demo_matched(
    args: argparse.Namespace, robot: Robot, show: Any, live: LiveView | None
) -> DemoResult:
    """The demo on the simulator that is the law's model (identified there unless told)."""
    from ffn.control import law_class
    from ffn.demo import run_demo

    estimates: Estimates | None
    tuning: dict[str, Any] | None = None
    if law_class(args.law).needs == "identified":  # identified dynamics, not the URDF's
        estimates, label, tuning = _demo_dynamics(args, robot)
    else:
        estimates, label = _demo_estimates(args, robot)
    return run_demo(
        robot,
        servo=args.servo,
        law=args.law,
        progress=show,
        estimates=estimates,
        estimates_label=label,
        compare_exact=estimates is not None,
        follow=None if live is None else live.follower,
        tuning=tuning,
    )


def _finish(
    args: argparse.Namespace,
    robot: Robot,
    result: DemoResult,
    live: LiveView | None,
    start: float,
) -> int:
    """Print the table, write the outputs, hold a live view."""
    print(
        f"robot {robot.name} ({robot.nq} joints), truth profile {result.servo_profile}, "
        f"servo {result.servo}, law {args.law}, estimates {result.estimates}, "
        f"tip push {result.push.peak_n:g} N along -x"
    )
    _print_demo_table(result)
    runs = _write_outputs(args, robot, result, live is not None)
    print(f"done in {time.perf_counter() - start:.1f} s")
    if live is not None:
        _hold_live(live, runs)
    return 0


def _start_live(robot: Robot, speed: float) -> LiveView:
    """A live view on 127.0.0.1, once a browser has connected."""
    from ffn.demo import PAPER_CASES
    from ffn.viz.live import LiveView

    live = LiveView(robot, len(PAPER_CASES), force_scale_n=robot.demo_push_n, speed=speed)
    print(f"live view: {live.url} (open it; the runs stream once a browser is connected)")
    try:
        live.wait_for_browser()
    except BaseException:
        live.close()
        raise
    return live


def _write_outputs(
    args: argparse.Namespace, robot: Robot, result: DemoResult, live: bool
) -> list[ReplayRun]:
    """Plots, the JSON, saved runs and the replay page, as asked; the runs for a live view."""
    if not args.no_plots:
        from ffn.plots import plot_demo

        paths = plot_demo(result, args.out)
        print(f"plots: {', '.join(str(p) for p in paths)}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(result.as_dict(), indent=2) + "\n")
        print(f"numbers: {args.json}")
    if args.html is None and args.save is None and not live:
        return []
    from ffn.viz.replay import runs_from_demo, write_replay_html

    runs = runs_from_demo(result)
    if args.save is not None:
        from ffn.viz.store import save_runs

        saved = save_runs(args.save, args.robot, runs, joints=robot.joint_names)
        print(f"runs: {saved}")
    if args.html is not None:
        title = f"ffn demo: {robot.name}, servo {args.servo}, law {args.law}"
        print(f"replay page: {write_replay_html(robot, runs, args.html, title=title)}")
    return runs


def _hold_live(live: LiveView, runs: Sequence[ReplayRun]) -> None:
    """Give the live page the whole replay, then serve it until Ctrl-C."""
    from ffn.viz.live import hold

    try:
        live.show_replay(runs)
        print(f"live view: {live.url} has the replay (play, pause, scrub); Ctrl-C ends")
        hold()
    finally:
        live.close()


def _demo_on_profile(
    args: argparse.Namespace, robot: Robot, show: Any, live: LiveView | None
) -> DemoResult:
    """The demo on a truth profile's arm: the law built from what was measured on it."""
    import dataclasses

    from ffn.control import law_class
    from ffn.demo import run_demo_on_profile
    from ffn.ident import commission, identify, load_model
    from ffn.sim.profiles import build_arm, profile_estimates

    prof = args.servo_profile
    if args.servo != "ppi":
        raise ParameterError(
            f"--servo {args.servo} runs on --servo-profile matched only; a truth profile "
            f"brings its own servo (got --servo-profile {prof})"
        )
    if law_class(args.law).needs != "documentation":
        raise ParameterError(
            f"--law {args.law} needs the arm's {law_class(args.law).needs}; on a truth "
            f"profile the demo runs the laws built from measurements alone (use "
            f"--servo-profile matched for it)"
        )
    if args.exact and args.model is not None:
        raise ParameterError("--exact and --model exclude each other: give one")
    truth = profile_estimates(robot, prof)
    exact = None
    if args.exact:
        print(f"commissioning {robot.name}'s servo on the {prof} arm first")
        model = commission(robot, build_arm(robot, prof)).arm_model(truth)
        label = f"exact ({prof} profile's own friction and gravity, commissioned servo)"
    elif args.model is not None:
        model = load_model(args.model, robot)
        label = f"identified ({args.model})"
        exact = dataclasses.replace(model, estimates=truth)
    else:
        print(
            f"commissioning and identifying {robot.name} on the {prof} arm first "
            "(section 2.4; `ffn identify --servo-profile` saves it)"
        )
        ident = identify(robot, build_arm(robot, prof), progress=_stage_progress)
        print(f"identified in {ident.wall_s:.1f} s ({ident.simulated_s:.0f} s of arm motion)")
        model = ident.arm_model()
        label = "identified (ffn identify on the same arm)"
        exact = dataclasses.replace(model, estimates=truth)
    return run_demo_on_profile(
        robot,
        prof,
        model,
        law=args.law,
        exact=exact,
        estimates_label=label,
        progress=show,
        follow=None if live is None else live.follower,
    )


def _demo_estimates(args: argparse.Namespace, robot: Robot) -> tuple[Estimates | None, str]:
    """The estimates the demo runs on: a model file, a fresh identification, or the truth."""
    if args.exact:
        if args.model is not None:
            raise ParameterError("--exact and --model exclude each other: give one")
        return None, "exact (simulator truth)"
    if args.model is not None:
        from ffn.ident import load_estimates

        return load_estimates(args.model, robot), f"identified ({args.model})"
    from ffn.ident import identify

    print(f"identifying {robot.name} first (section 2.4; `ffn identify --out` saves it)")
    ident = identify(robot, progress=_stage_progress)
    print(f"identified in {ident.wall_s:.1f} s ({ident.simulated_s:.0f} s of arm motion)")
    return ident.estimates(), "identified (ffn identify, no noise)"


def _demo_dynamics(args: argparse.Namespace, robot: Robot) -> tuple[Estimates, str, dict[str, Any]]:
    """Estimates and identified dynamics: a model file's, or identified first (matched arm)."""
    if args.exact:
        raise ParameterError("--exact has no identified dynamics: use --law faithful-model")
    if args.model is not None:
        from ffn.ident import load_model

        arm = load_model(args.model, robot)
        if arm.dynamics is None:
            raise ParameterError(f"{args.model} has no dynamics: `ffn identify --dynamics`")
        return arm.estimates, f"identified ({args.model})", {"dynamics": arm.dynamics}
    from ffn.ident import identify_dynamics
    from ffn.sim import SimulatedArm

    print(f"identifying {robot.name}'s dynamics first (`ffn identify --dynamics --out` saves it)")
    found = identify_dynamics(robot, SimulatedArm(robot), progress=_stage_progress)
    print(f"identified in {found.wall_s:.1f} s ({found.simulated_s:.0f} s of arm motion)")
    label = "identified (ffn identify --dynamics, no noise)"
    return found.estimates(robot), label, {"dynamics": found.dynamics()}


def _print_demo_table(result: DemoResult) -> None:
    compare = any(c.exact is not None for c in result.cases)
    header = (
        f"{'cf':>5} {'cd':>5} {'cg':>5} {'nrmse':>9} {'tip err mm':>11} "
        f"{'peak mm':>9} {'ideal mm':>9}  {'stable':6}"
    )
    if compare:
        header += f" | exact: {'nrmse':>9} {'tip err mm':>11}"
    print(header)
    print("-" * len(header))
    for c in result.cases:
        r = c.realised
        if c.stable:
            line = (
                f"{c.cf:5g} {c.cd:5g} {c.cg:5g} {c.nrmse:9.3g} {c.max_tip_error_mm:11.1f} "
                f"{c.peak_tip_displacement_mm:9.1f} {c.ideal_peak_tip_displacement_mm:9.1f}  "
                f"{'yes':6}"
            )
        else:
            line = (
                f"{c.cf:5g} {c.cd:5g} {c.cg:5g} {'-':>9} {'-':>11} "
                f"{c.peak_tip_displacement_mm:9.1f} {c.ideal_peak_tip_displacement_mm:9.1f}  "
                f"{'no':6}"
            )
        if c.exact is not None:
            e = c.exact
            if e.stable:
                line += f" |        {e.nrmse:9.3g} {e.max_tip_error_mm:11.1f}"
            else:
                line += f" |        {'-':>9} {'-':>11} (trips)"
        if not c.stable:
            line += f"  trips: {r.trip_reason} at {r.trip_time_s:.3f} s"
        print(line)
