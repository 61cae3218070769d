"""``ffn identify``: commissioning and section 2.4 on the simulated arm, and its report."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from ffn.cli._shared import _stage_progress
from ffn.errors import ParameterError
from ffn.files import atomic_write_text
from ffn.files import check_outputs as _check_outputs

if TYPE_CHECKING:
    pass


def _identify(args: argparse.Namespace) -> int:
    from ffn.ident import identify, save_model
    from ffn.ident.report import identification_report, plot_identification
    from ffn.robot import load_robot
    from ffn.sim import true_estimates

    if not args.noise >= 0:
        raise ParameterError(f"--noise must be >= 0 (monitor units), got {args.noise}")
    _check_outputs(args, files=("out", "json"), folders=("plots",))
    robot = load_robot(args.robot)
    from ffn.sim.profiles import build_arm

    if args.dynamics:  # docs/dynamics.md
        import numpy as np

        from ffn.ident.dynamics_report import run_dynamics_command
        from ffn.sim.truth import dynamic_parameters

        truth = np.concatenate([dynamic_parameters(robot), robot.model.armature])
        run_dynamics_command(
            robot, build_arm(robot, args.servo_profile), profile=args.servo_profile,
            truth_full=truth,
            truth_estimates=true_estimates(robot), out=args.out, json_path=args.json,
            progress=_stage_progress,
        )  # fmt: skip
        return 0
    arm = None if args.servo_profile == "matched" else build_arm(robot, args.servo_profile)
    ident = identify(robot, arm, noise_sigma=args.noise, seed=args.seed, progress=_stage_progress)
    # the truth to compare with: the profile's own friction and gravity as its monitor
    # reports them (a torque constant off nominal, a bias, warm gears), not the robot file's
    from ffn.sim.profiles import profile_estimates

    report = identification_report(robot, ident, profile_estimates(robot, args.servo_profile))
    _print_identification(report)
    print(
        f"{ident.simulated_s:.0f} s of arm motion, identified in {ident.wall_s:.1f} s "
        f"(monitor noise sigma {args.noise:g})"
    )
    if args.out is not None:
        print(f"model: {save_model(args.out, robot, ident.estimates())}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
        print(f"report: {args.json}")
    if args.plots is not None:
        paths = plot_identification(robot, ident, args.plots)
        print(f"plots: {', '.join(str(p) for p in paths)}")
    return 0


def _print_identification(report: dict[str, object]) -> None:
    """A table per quantity: identified, true, error (monitor units)."""
    rows: list[tuple[str, list[float], list[float], list[float]]] = []
    fr, tr = report["friction"], report["truth"]
    err = report["errors_pct"]
    assert isinstance(fr, dict) and isinstance(tr, dict) and isinstance(err, dict)
    g, tg = report["gravity"], tr["gravity"]
    assert isinstance(g, dict)
    rows.append(("D", fr["viscous"], tr["friction"]["viscous"], err["viscous"]))
    rows.append(("mu", fr["coulomb"], tr["friction"]["coulomb"], err["coulomb"]))
    rows.append(("a", g["a"], tg["a"], err["a"]))
    rows.append(("b", g["b"], tg["b"], err["b"]))
    rows.append(("T [s]", g["time_constants"], tg["time_constants"], err["time_constants"]))
    print(f"{'':8} {'identified':>12} {'true':>12} {'error %':>9}")
    for name, ident_v, true_v, e in rows:
        for i, (x, y, z) in enumerate(zip(ident_v, true_v, e, strict=True)):
            label = f"{name}[{i}]"
            shown = "-" if z is None else f"{z:.3g}"
            print(f"{label:8} {x:12.5g} {y:12.5g} {shown:>9}")
    true_pct = tg["heldout_residual_pct"]  # None where the arm's true gravity is not known
    shown_true = "not known on this arm" if true_pct is None else f"{true_pct:.3g} %"
    print(
        f"gravity: condition number {g['condition_number']:.3g}, held-out residual "
        f"{g['heldout_residual_pct']:.3g} % of the gravity torque range "
        f"(the true model: {shown_true}); a in {g['a_unit']} units"
    )
