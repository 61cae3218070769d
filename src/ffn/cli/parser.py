"""The ``ffn`` command's arguments: one declarative table of subcommands and options."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ffn import __version__
from ffn.control import DEFAULT_LAW, LAWS
from ffn.sim.servo import SERVOS

if TYPE_CHECKING:
    pass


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
        "--servo-profile",
        default="typical",
        choices=("matched", "typical", "harsh"),
        help="the simulated arm's truth profile (docs/truth.md; default: typical, an arm "
        "that is not the law's model; matched: the simulator the law was designed on)",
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
    demo.add_argument(
        "--model",
        type=Path,
        default=None,
        help="identified model from `ffn identify --out` (default: identify the arm first)",
    )
    demo.add_argument(
        "--exact",
        action="store_true",
        help="run on the simulator's true values only (skip identification)",
    )
    demo.add_argument(
        "--html", type=Path, default=None, help="write an offline meshcat replay page here"
    )
    demo.add_argument("--save", type=Path, default=None, help="save the runs (.npz) for `ffn view`")
    _live_arguments(demo)

    sub.add_parser("robots", help="list the robot registry")

    ident = sub.add_parser(
        "identify", help="section 2.4 on the simulated arm: T, gravity, friction"
    )
    ident.add_argument("robot", help="registry name, example-robot-data name or URDF path")
    ident.add_argument(
        "--out", type=Path, default=None, help="write the identified model (JSON) here"
    )
    ident.add_argument("--json", type=Path, default=None, help="write the report (JSON) here")
    ident.add_argument(
        "--plots", type=Path, default=None, help="folder for the Fig. 4 / Fig. 5 plots"
    )
    ident.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="Gaussian noise on the monitor reading, standard deviation [monitor unit]",
    )
    ident.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    ident.add_argument(
        "--dynamics",
        action="store_true",
        help="identify the inertial parameters, friction and gravity jointly from planned "
        "excitation motions instead (docs/dynamics.md)",
    )
    ident.add_argument(
        "--servo-profile",
        default="matched",
        choices=("matched", "typical", "harsh"),
        help="the simulated arm's truth profile (docs/truth.md; default: matched)",
    )

    view = sub.add_parser(
        "view", help="show saved runs (from `ffn demo --save`) in meshcat: live or a page"
    )
    view.add_argument("result", type=Path, help="a .npz file written by `ffn demo --save`")
    view.add_argument(
        "--html", type=Path, default=None, help="write an offline replay page (no live server)"
    )
    view.add_argument(
        "--runs",
        type=int,
        nargs="+",
        default=None,
        help="which runs to show, from 1 (default: all)",
    )
    _live_arguments(view)

    bench = sub.add_parser(
        "bench", help="the benchmark suite: robots x laws x coefficient sets x scenarios"
    )
    bench.add_argument(
        "--quick",
        action="store_true",
        help="the paper's three cases, tip push, on mk3s and kr6r900 only",
    )
    bench.add_argument("--json", type=Path, default=None, help="write the rows to this file")
    bench.add_argument("--markdown", type=Path, default=None, help="write a table to this file")
    bench.add_argument("--plots", type=Path, default=None, help="one PNG per robot in this folder")
    bench.add_argument(
        "--jobs", type=int, default=None, help="worker processes (default: os.cpu_count())"
    )
    bench.add_argument(
        "--executor",
        default="local",
        choices=("local", "dask"),
        help="where the runs go: a local process pool (default) or Dask (docs/scale.md)",
    )
    bench.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --executor dask: a running scheduler, tcp://HOST:8786 (default: a local "
        "cluster of --jobs workers)",
    )
    bench.add_argument("--robots", nargs="+", default=None, help="suite robots to run")
    bench.add_argument(
        "--laws",
        nargs="+",
        default=None,
        help=f"laws to run (default: paper and the default law, now {DEFAULT_LAW})",
    )
    bench.add_argument("--scenarios", nargs="+", default=None, help="suite scenarios to run")
    bench.add_argument(
        "--baseline", type=Path, default=None, help="a saved --json run to compare with"
    )
    bench.add_argument(
        "--estimates",
        default="exact",
        choices=("exact", "identified"),
        help="run on the simulator's truth (default) or identify each robot first",
    )
    bench.add_argument(
        "--servo-profile",
        default="matched",
        choices=("matched", "typical", "harsh", "random"),
        help="the simulated arms' truth profile (docs/truth.md); off matched the model-free "
        "laws run on what commissioning measured (default: matched)",
    )
    bench.add_argument(
        "--draws",
        type=int,
        default=None,
        help="random profile: draws of each run (default 1); typical, harsh: noise seeds of "
        "each run (default: the profile as it is, noise seed 0)",
    )
    bench.add_argument(
        "--seed",
        type=int,
        default=None,
        help="the first draw's (random) or noise seed (typical, harsh); default 0",
    )
    bench.add_argument(
        "--models", type=Path, default=None, help="keep the identified models in this folder"
    )
    bench.add_argument(
        "--rest-hold",
        action="store_true",
        help="run each law behind the cell's rest hold (ffn.runtime.RestHold), as a cell "
        "runs it (default: the law alone)",
    )

    from ffn.cli.scenario import add_arguments as scenario_arguments

    scenario_arguments(
        sub.add_parser(
            "scenario", help="the applications of section 4.2 (teach, collision, pullout)"
        )
    )

    from ffn.realtime.command import add_arguments as realtime_arguments

    realtime_arguments(
        sub.add_parser("realtime", help="a law in real time over UDP on loopback, and its floor")
    )
    return parser


def _live_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--live",
        action="store_true",
        help="stream to a meshcat server on 127.0.0.1 (prints its URL; Ctrl-C ends)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="live pace: simulated seconds per wall second (default: 1, real time)",
    )
