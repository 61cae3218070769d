"""Reporting: the JSON document, the Markdown tables, a saved run beside a new one, the plots."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ffn.bench.records import Row, SuiteResult
from ffn.bench.suite import suite_scenarios
from ffn.control import DEFAULT_LAW
from ffn.errors import ParameterError
from ffn.files import save_figure

__all__ = [
    "compare",
    "plot_suite",
    "profile_lines",
    "safety_lines",
    "summary_lines",
    "to_json",
    "to_markdown",
]

#: The nrmse bounds of issue 4 for the faithful law: 0.05, and the goal 0.02 [-].
NRMSE_BOUND, NRMSE_GOAL = 0.05, 0.02
#: Issue 4's bound on the tip drift with no force for 10 s [mm].
DRIFT_BOUND_MM = 1.0


def to_json(result: SuiteResult) -> str:
    """The ``--json`` document (:meth:`SuiteResult.as_dict`), indented for people."""
    return json.dumps(result.as_dict(), indent=2)


def _cell(x: object, fmt: str) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format(x, fmt)


def summary_lines(rows: Sequence[Row]) -> list[str]:
    """Per law and scenario: how many runs were stable and within issue 4's bounds (Markdown).

    The bounds are the issue's for the faithful law: nrmse <= 0.05 (goal 0.02) and, with no
    force for 10 s, tip drift under 1 mm. A tripped run meets none of them.
    """
    lines = [
        "| law | scenario | runs | stable | nrmse <= 0.05 | nrmse <= 0.02 | worst nrmse "
        "| loaded nrmse <= 0.05 | drift < 1 mm | worst drift [mm] | came to rest |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for law, scenario in dict.fromkeys((r.law, r.scenario) for r in rows):
        sub = [r for r in rows if r.law == law and r.scenario == scenario]
        lines.append("| " + " | ".join([law, scenario, *_summary_cells(sub)]) + " |")
    return lines


def _summary_cells(sub: Sequence[Row]) -> list[str]:
    """The cells after law and scenario of one summary line."""
    n, measure = len(sub), sub[0].measure
    stable = [r for r in sub if r.stable]
    cells = [str(n), f"{len(stable)}/{n}"]
    if measure in ("fidelity", "settle"):
        values = [r.nrmse for r in stable if r.nrmse is not None]
        worst = f"{max(values):.3g}" if len(values) == n else "trips" if values else "-"
        loaded = [r.loaded_nrmse for r in stable if r.loaded_nrmse is not None]
        cells += [
            f"{sum(v <= NRMSE_BOUND for v in values)}/{n}",
            f"{sum(v <= NRMSE_GOAL for v in values)}/{n}",
            worst,
            f"{sum(v <= NRMSE_BOUND for v in loaded)}/{n}",
        ]
    else:
        cells += ["-", "-", "-", "-"]
    if measure == "drift":
        drifts = [r.drift_mm for r in stable if r.drift_mm is not None]
        cells += [
            f"{sum(d < DRIFT_BOUND_MM for d in drifts)}/{n}",
            f"{max(drifts):.2g}" if len(drifts) == n else "trips",
        ]
    else:
        cells += ["-", "-"]
    if measure == "settle":
        cells.append(f"{sum(bool(r.came_to_rest) for r in stable)}/{n}")
    else:
        cells.append("-")
    return cells


def safety_lines(rows: Sequence[Row]) -> list[str]:
    """The safety rows (issue 12) as a Markdown table: limits, caps, hold, the case's measures.

    Measures: drift [mm], breakaway [N] (at the release / at 1 mm), nrmse (with / without
    the rest hold), jump [encoder steps] and torque change [% of the largest gravity
    torque], held motion ([rad] for joints, [mm] / [mrad] for TCP axes) and free motion.
    """
    lines = [
        "| robot | scenario | outside | over cap | over TCP cap | held | tip mm | events "
        "| measured | trip |",
        "|---|---|---|---|---|---|---:|---:|---|---|",
    ]
    for r in rows:
        f = r.safety
        if f is None:
            continue
        lines.append(
            f"| {r.robot} | {r.scenario} | {_cell(f.reference_outside_limits, '')} "
            f"| {_cell(f.velocity_cap_exceeded, '')} | {_cell(f.tcp_speed_cap_exceeded, '')} "
            f"| {_cell(f.held, '')} | {f.tip_travel_mm:.3g} | {len(f.events)} "
            f"| {_measured(f.measured)} | {f.trip or '-'} |"
        )
    return lines


def _measured(m: Any) -> str:
    """A safety row's own measures, in a few words."""
    if m is None:
        return "-"
    torque = m.torque_change_fraction
    axes = " rad" if m.held_rotation_mrad is None else " mm"  # joints, or TCP axes
    pairs = (
        ("drift", m.drift_mm, ".3g", " mm"),
        ("breakaway", m.breakaway_n, ".2f", " N"),
        ("at 1 mm", m.breakaway_motion_n, ".2f", " N"),
        ("nrmse", m.nrmse, ".3g", ""),
        ("without", m.nrmse_without, ".3g", ""),
        ("jump", m.jump_encoder_steps, ".3g", " steps"),
        ("torque", None if torque is None else 100 * torque, ".3g", " %"),
        ("held", m.held_motion, ".3g", axes),
        ("held rot", m.held_rotation_mrad, ".3g", " mrad"),
        ("free", m.free_motion, ".3g", axes),
    )
    parts = []
    for name, value, fmt, unit in pairs:
        if value is not None:
            parts.append(f"{name} {value:{fmt}}{unit}")
    return ", ".join(parts) or "-"


def _table_line(r: Row) -> str:
    """One row of the suite's Markdown table."""
    stable = "yes" if r.stable else f"no: {r.trip_reason} at {r.trip_time_s:.3f} s"
    rest = r.came_to_rest
    rest_cell = (
        "-"
        if rest is None
        else f"{'yes' if rest else 'no'} ({_cell(r.residual_speed_mm_s, '.2g')} mm/s)"
    )
    return (
        f"| {r.robot} | {r.law} | {r.scenario} | "
        f"({r.cf:g}, {r.cd:g}, {r.cg:g}) | {_cell(r.nrmse, '.3g')} | "
        f"{_cell(r.max_tip_error_mm, '.3g')} | {_cell(r.drift_mm, '.3g')} | "
        f"{stable} | {rest_cell} | {r.peak_force_n:.0f} | "
        f"{_cell(r.step_us_median, '.1f')} / {_cell(r.step_us_p95, '.1f')} | "
        f"{_cell(r.realtime_factor, '.1f')} |"
    )


def profile_lines(rows: Sequence[Row]) -> list[str]:
    """Per robot, law and coefficient set on a truth profile: the runs' spread (Markdown).

    Fraction stable, nrmse at the 50th and 90th percentile and the worst, over every draw and
    fidelity scenario (a tripped run counts as infinitely far from eq. (6)), and the range of
    the cf the laws realised (a bound of the law acts where it is above cf; nrmse is measured
    against eq. (6) at the cf asked for).
    """
    lines = [
        "| robot | law | profile | (cf, cd, cg) | runs | stable | nrmse p50 | nrmse p90 | worst "
        "| cf_realised |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---|",
    ]
    groups: dict[tuple[Any, ...], list[Row]] = {}
    for r in rows:
        if r.safety is None and r.measure in ("fidelity", "settle"):
            key = (r.robot, r.law, r.servo_profile, r.cf, r.cd, r.cg)
            groups.setdefault(key, []).append(r)
    for (robot, law, prof, cf, cd, cg), sub in groups.items():
        values = np.array([r.nrmse if r.stable and r.nrmse is not None else np.inf for r in sub])
        stable = sum(r.stable for r in sub)
        # an observed value at each percentile (no interpolation between tripped runs)
        p50, p90 = (float(np.percentile(values, p, method="inverted_cdf")) for p in (50, 90))
        realised = [r.cf_realised for r in sub if r.cf_realised is not None]
        lo, hi = (min(realised), max(realised)) if realised else (None, None)
        spread = _cell(lo, ".3g") if lo == hi else f"{lo:.3g}-{hi:.3g}"
        lines.append(
            f"| {robot} | {law} | {prof} | ({cf:g}, {cd:g}, {cg:g}) | {len(sub)} | "
            f"{stable / len(sub):.0%} | {_cell(p50, '.3g')} | {_cell(p90, '.3g')} | "
            f"{_cell(float(values.max()), '.3g')} | {spread} |"
        )
    return lines


def to_markdown(result: SuiteResult) -> str:
    """The suite as a Markdown table, with its summary and figures below."""
    lines = [
        "| robot | law | scenario | (cf, cd, cg) | nrmse | tip err [mm] | drift [mm] | stable "
        "| at rest | peak F [N] | step med / p95 [us] | RT factor |",
        "|---|---|---|---|---:|---:|---:|---|---|---:|---:|---:|",
    ]
    lines.extend(_table_line(r) for r in result.rows)
    lines.append("")
    lines.extend(summary_lines(result.rows))
    if any(r.safety is not None for r in result.rows):
        lines.append("")
        lines.extend(safety_lines(result.rows))
    if any(r.servo_profile != "matched" for r in result.rows):
        lines.append("")
        lines.extend(profile_lines(result.rows))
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
        f"{result.estimates} estimates"
        f"{'; laws behind the rest hold (ffn.runtime.RestHold)' if result.rest_hold else ''}"
        f"{load}."
    )
    return "\n".join(lines) + "\n"


def compare(baseline: Mapping[str, Any], result: SuiteResult) -> str:
    """The rows of ``result`` beside the same rows of a saved ``--json`` document, as Markdown.

    Rows match on (robot, law, scenario, cf, cd, cg); rows found on one side only are
    listed as such. ParameterError if the document has no ``results`` list.
    """
    old_rows = baseline.get("results") if isinstance(baseline, Mapping) else None
    if not isinstance(old_rows, list):
        raise ParameterError("a baseline must be an `ffn bench --json` document with 'results'")
    names = ("robot", "law", "scenario", "cf", "cd", "cg")
    old = {tuple(r.get(k) for k in names): r for r in old_rows if isinstance(r, dict)}
    lines = [
        "| robot | law | scenario | (cf, cd, cg) | nrmse before / now | stable before / now "
        "| step med before / now [us] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        o = old.pop(r.key, None)
        if o is None:
            before = ("new", "new", "new")
        else:
            before = (
                _cell(o.get("nrmse"), ".3g"),
                _cell(o.get("stable"), ""),
                _cell(o.get("step_us_median"), ".1f"),
            )
        lines.append(
            f"| {r.robot} | {r.law} | {r.scenario} | ({r.cf:g}, {r.cd:g}, "
            f"{r.cg:g}) | {before[0]} / {_cell(r.nrmse, '.3g')} | "
            f"{before[1]} / {_cell(r.stable, '')} | "
            f"{before[2]} / {_cell(r.step_us_median, '.1f')} |"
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

    paths = []
    order = [s.name for s in suite_scenarios()]
    sets = sorted({k[3:] for k in result.traces})
    colour = {c: f"C{i % 10}" for i, c in enumerate(sets)}  # one colour per (cf, cd, cg)
    for name in dict.fromkeys(key[0] for key in result.traces):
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
                    tr, c = result.traces[key], colour[key[3:]]
                    label = f"({key[3]:g}, {key[4]:g}, {key[5]:g})"
                    ax.plot(tr.t, tr.tip_mm, color=c, label=label)
                    ax.plot(tr.t_ideal, tr.ideal_tip_mm, "--", color=c)
                    if tr.trip is not None:
                        ax.plot(*tr.trip, "x", color=c, markersize=8)
                ax.set_title(f"{name}, law {law}, {scenario}", fontsize=9)
                ax.set_xlabel("time [s]")
                ax.set_ylabel("tip travel [mm]")
                ax.grid(alpha=0.3)
                ax.legend(
                    fontsize=7, title="(cf, cd, cg); dashed: eq. (6); x: trip", title_fontsize=7
                )
        try:
            paths.append(save_figure(fig, folder / f"bench_{name}.png", dpi=110))
        finally:
            plt.close(fig)
    return paths
