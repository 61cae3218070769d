"""The ``ffn`` command: ``ffn demo``, ``ffn robots``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ffn import __version__
from ffn.control.forcefree import DEFAULT_LAW, LAWS
from ffn.errors import FfnError
from ffn.sim.servo import SERVOS

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ffn", description="Sensorless forcefree control for industrial arms."
    )
    parser.add_argument("--version", action="version", version=f"ffn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser(
        "demo", help="the paper's section 3.3 experiment: a tip push, three coefficient sets"
    )
    demo.add_argument(
        "--robot",
        default="mk3s",
        help="registry name, example-robot-data name or URDF path (default: mk3s)",
    )
    demo.add_argument(
        "--servo",
        default="ppi",
        choices=sorted(SERVOS),
        help="servo model (default: ppi, the industrial P-PI cascade)",
    )
    demo.add_argument(
        "--law",
        default=DEFAULT_LAW,
        choices=sorted(LAWS),
        help=f"forcefree law (default: {DEFAULT_LAW})",
    )
    demo.add_argument(
        "--out",
        type=Path,
        default=Path("ffn-demo"),
        help="folder for the plots (default: ./ffn-demo)",
    )
    demo.add_argument("--json", type=Path, default=None, help="write the numbers to this file")
    demo.add_argument("--no-plots", action="store_true", help="skip the PNG plots")

    sub.add_parser("robots", help="list the robot registry")
    return parser


def _demo(args: argparse.Namespace) -> int:
    from ffn.demo import run_demo
    from ffn.robot import load_robot

    robot = load_robot(args.robot)
    start = time.perf_counter()

    def progress(i: int, n: int, case: object) -> None:
        print(f"\r[{'#' * i}{'.' * (n - i)}] case {i}/{n}", end="", file=sys.stderr, flush=True)

    result = run_demo(robot, servo=args.servo, law=args.law, progress=progress)
    print(file=sys.stderr)
    print(
        f"robot {robot.name} ({robot.nq} joints), servo {args.servo}, law {args.law}, "
        f"estimates exact (simulator truth), tip push {result.push.peak_n:g} N along -x"
    )
    header = (
        f"{'cf':>5} {'cd':>5} {'cg':>5} {'nrmse':>9} {'tip err mm':>11} "
        f"{'peak mm':>9} {'ideal mm':>9}  stable"
    )
    print(header)
    print("-" * len(header))
    for c in result.cases:
        if c.stable:
            print(
                f"{c.cf:5g} {c.cd:5g} {c.cg:5g} {c.nrmse:9.3g} {c.max_tip_error_mm:11.1f} "
                f"{c.peak_tip_displacement_mm:9.1f} {c.ideal_peak_tip_displacement_mm:9.1f}  yes"
            )
        else:
            r = c.realised
            print(
                f"{c.cf:5g} {c.cd:5g} {c.cg:5g} {'-':>9} {'-':>11} "
                f"{c.peak_tip_displacement_mm:9.1f} {c.ideal_peak_tip_displacement_mm:9.1f}  "
                f"no: {r.trip_reason} at {r.trip_time_s:.3f} s"
            )
    if not args.no_plots:
        from ffn.plots import plot_demo

        paths = plot_demo(result, args.out)
        print(f"plots: {', '.join(str(p) for p in paths)}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.as_dict(), indent=2) + "\n")
        print(f"numbers: {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _robots(args: argparse.Namespace) -> int:
    from ffn.robot import load_robot, registry_names

    for name in registry_names():
        robot = load_robot(name)
        print(f"{name:10} {robot.nq} joints  {robot.description}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ffn`` command; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            return _demo(args)
        return _robots(args)
    except FfnError as err:
        print(f"ffn: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
