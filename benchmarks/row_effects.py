"""Which truth effect limits each bench row that misses its target (issue 11).

Takes the rows of a saved ``ffn bench --servo-profile typical --json PATH`` run (or
``--profile harsh``) that are stable at cf = 1 (or ``--cf``) and read above ``--threshold``
(on the loaded joints' nrmse, ffn.metrics.loaded_nrmse, or with ``--measure nrmse`` on all
joints), and runs each again with one truth effect at a time set back to its ``matched``
value, and with a few groups of effects (the friction law, the gears, the physics engine,
all sensing, all delays and lags, all gain errors). Every variant's arm is commissioned anew
and the law is built from what commissioning measured on it, with the variant's own
friction and gravity as estimates, as ``ffn bench`` does on a profile; the run is the
bench's own (:func:`ffn.bench.profile_runs.run_law_on`), with the profile's noise seed.

``--robots`` keeps those robots' rows; ``--law-option NAME=NUMBER`` passes the law's own
arguments to every run (the rows' sensitivity to the law's tuning, beside the truth's).

A cell that falls below the threshold names an effect that alone sets the row; a row that no
single effect mends needs several. The variants change the truth, never the law.

    ffn bench --servo-profile typical --laws faithful --scenarios tip-push middle-push \\
        release --json /tmp/typical.json
    python benchmarks/row_effects.py --bench /tmp/typical.json --json /tmp/row_effects.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from ffn.bench.plan import plan
from ffn.bench.profile_runs import commissioned_model, run_law_on
from ffn.bench.suite import robot_model
from ffn.control import from_identification
from ffn.metrics import loaded_nrmse, nrmse
from ffn.sim.profiles import EFFECTS, TruthProfile, profile

#: Groups of effects set back together: name -> the profile fields and their values.
GROUPS: dict[str, dict[str, Any]] = {
    "tanh friction": {"friction": "tanh"},
    "rigid gears": {"gear_elasticity": False},
    "Pinocchio, Euler": {"physics": "pinocchio", "integrator": "euler", "physics_substeps": 1},
    "all sensing": {
        "monitor_noise_fraction": 0.0,
        "monitor_bias_fraction": 0.0,
        "monitor_quantum_fraction": 0.0,
        "encoder_bits": None,
    },
    "all delays": {
        "reference_delay_periods": 0.0,
        "monitor_delay_periods": 0.0,
        "current_lag_s": 0.0,
        "velocity_filter_s": 0.0,
    },
    "all gains": {"kp_error": 0.0, "kv_error": 0.0, "ti_error": 0.0, "ktau_error": 0.0},
}


def variants() -> dict[str, dict[str, Any]]:
    """Every variant: the profile as it is, each effect at its ``matched`` value, the groups."""
    matched = profile("matched")
    out: dict[str, dict[str, Any]] = {"as is": {}}
    for effect in EFFECTS:
        out[effect.field] = {effect.field: getattr(matched, effect.field)}
    out.update(GROUPS)
    return out


def measure(
    row: dict[str, Any],
    variant: str,
    base: str,
    seed: int | None = None,
    law_options: dict[str, float] | None = None,
) -> dict[str, Any]:
    """``row`` (a bench row) run again on ``base`` with ``variant``'s fields set.

    ``seed``: the profile's noise seed (None: the bench's); ``law_options``: the law's own
    arguments (e.g. ``damping_corner_hz``), none by default.
    """
    case = (row["cf"], row["cd"], row["cg"])
    tasks = plan(
        robots=[row["robot"]], laws=[row["law"]], scenarios=[row["scenario"]], servo_profile=base
    )
    (task,) = (t for t in tasks if (t.cf, t.cd, t.cg) == case)
    fields = variants()[variant]
    prof: TruthProfile = profile(base, seed)
    if fields:
        prof = dataclasses.replace(prof, name=f"{base}, {variant}", **fields)
    robot = robot_model(row["robot"])
    spec = task.scenario.force
    force = None if spec is None else spec.build(robot, task.robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the commissioning's notes on what it could not tell
        model = commissioned_model(robot, prof)
        law = from_identification(
            model, cf=task.cf, cd=task.cd, cg=task.cg, law=task.law, **(law_options or {})
        )
        real, ideal, _ = run_law_on(task, force, prof, law)
    out: dict[str, Any] = {
        "robot": row["robot"],
        "scenario": row["scenario"],
        "case": list(case),
        "variant": variant,
        "seed": seed,
        "stable": bool(real.stable),
        "nrmse": None,
        "loaded_nrmse": None,
    }
    if real.stable:
        out["nrmse"] = float(nrmse(real, ideal))
        frame = None if force is None else force.frame
        out["loaded_nrmse"] = loaded_nrmse(robot, real, ideal, frame)[0]
    return out


def _misses(
    rows: list[dict[str, Any]], measure_key: str, threshold: float, cf: float
) -> list[dict[str, Any]]:
    """The stable fidelity rows at ``cf`` above ``threshold`` on ``measure_key``."""
    return [
        r
        for r in rows
        if r.get("cf") == cf
        and r.get("stable")
        and r.get("measure") in ("fidelity", "settle")
        and r.get(measure_key) is not None
        and r[measure_key] > threshold
    ]


def _cell(run: dict[str, Any], key: str, threshold: float) -> str:
    """A run's figure for the table: the value, bold within ``threshold``, or "trips"."""
    value = run[key]
    if not run["stable"]:
        return "trips"
    if value is None:
        return "-"
    return f"**{value:.3f}**" if value <= threshold else f"{value:.3f}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench", required=True, help="a saved ffn bench --json run")
    parser.add_argument("--profile", default="typical", choices=("typical", "harsh"))
    parser.add_argument("--measure", default="loaded_nrmse", choices=("loaded_nrmse", "nrmse"))
    parser.add_argument("--threshold", type=float, default=0.05)
    parser.add_argument("--cf", type=float, default=1.0, help="the rows' cf (default 1)")
    parser.add_argument(
        "--seeds", type=int, default=0, help="also run each row as is on noise seeds 0..N-1"
    )
    parser.add_argument("--variants", nargs="+", help="run only these variants (default: all)")
    parser.add_argument("--robots", nargs="+", help="only these robots' rows (default: all)")
    parser.add_argument(
        "--law-option", nargs="+", default=[], help="the law's own NAME=NUMBER (every run)"
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write the runs here")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.seeds < 0:
        parser.error(f"--seeds must be >= 0, got {args.seeds}")
    if not args.threshold > 0:
        parser.error(f"--threshold must be > 0, got {args.threshold}")
    try:
        with open(args.bench, encoding="utf-8") as f:
            saved = json.load(f)
        results = saved["results"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        parser.error(f"--bench {args.bench!r} is not a saved ffn bench --json run: {err!r}")
    law_options = {}
    for item in args.law_option:
        name, _, text = item.partition("=")
        try:
            law_options[name] = float(text)
        except ValueError:
            parser.error(f"--law-option wants NAME=NUMBER, got {item!r}")
    rows = _misses(results, args.measure, args.threshold, args.cf)
    if args.robots:
        rows = [r for r in rows if r["robot"] in args.robots]
    if not rows:
        print(f"no stable cf = {args.cf:g} row above {args.threshold} on {args.measure}")
        return
    names = list(variants())
    if args.variants:
        unknown = [v for v in args.variants if v not in names]
        if unknown:
            parser.error(f"unknown variant(s) {unknown}; known: {', '.join(names)}")
        names = list(dict.fromkeys(args.variants))
    seeds: list[int | None] = [None] * len(names) + list(range(args.seeds))
    names += ["as is"] * args.seeds
    work = [
        (r, v, args.profile, s, law_options)
        for r in rows
        for v, s in zip(names, seeds, strict=True)
    ]
    print(f"{len(rows)} rows x {len(names)} runs on {args.profile}, law {law_options}", flush=True)
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(measure, *zip(*work, strict=True)))
    width = len(names) - args.seeds
    spread = [f"seeds 0-{args.seeds - 1}"] if args.seeds else []
    print("| row | " + " | ".join(names[:width] + spread) + " |")
    print("|---|" + "---:|" * (width + len(spread)))
    for i, row in enumerate(rows):
        mine = runs[i * len(names) : (i + 1) * len(names)]
        cells = [_cell(run, args.measure, args.threshold) for run in mine]
        if args.seeds:
            cells[width:] = [" / ".join(cells[width:])]
        label = f"{row['robot']} {row['scenario']} ({row['cf']:g}, {row['cd']:g}, {row['cg']:g})"
        print(f"| {label} | " + " | ".join(cells) + " |")
    print(f"cells: {args.measure}; bold: at or below {args.threshold}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(runs, f, indent=1)


if __name__ == "__main__":
    main()
