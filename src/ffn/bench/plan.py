"""Planning: which runs a suite makes, and the order its rows are reported in."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TypeVar

from ffn.bench.records import BenchRobot, Row, Scenario, Task
from ffn.bench.suite import (
    SCENARIO_GROUPS,
    SafetyScenario,
    safety_scenarios,
    suite_robots,
    suite_scenarios,
)
from ffn.control import DEFAULT_LAW, LAWS
from ffn.errors import ParameterError
from ffn.sim.profiles import PROFILES

__all__ = ["default_laws", "in_registry_order", "plan"]

_Record = TypeVar("_Record", BenchRobot, Scenario)


def default_laws() -> tuple[str, ...]:
    """The paper's literal law and the default law (once if they are the same)."""
    return tuple(dict.fromkeys(("paper", DEFAULT_LAW)))


def plan(
    *,
    quick: bool = False,
    robots: Sequence[str | BenchRobot] | None = None,
    laws: Sequence[str] | None = None,
    scenarios: Sequence[str | Scenario] | None = None,
    keep_traces: bool = False,
    servo_profile: str = "matched",
    draws: int | None = None,
    seed: int | None = None,
    rest_hold: bool = False,
) -> list[Task]:
    """The runs of a suite, longest first; ParameterError for an unknown name.

    ``robots`` and ``scenarios`` hold registry names or records (a record runs as given,
    so a scenario written as data needs no registry entry); None: the registry's, all or
    the ``quick`` ones. A scenario name may be a group's (``"safety"``: every safety
    scenario, which no default suite runs); a safety scenario runs with its own laws only.
    ``servo_profile`` names the truth profile every fidelity run's arm runs (ffn.sim.profiles);
    ``"random"`` runs ``draws`` draws (seeds ``seed``, ``seed + 1``, ...) of each run;
    ``"typical"`` and ``"harsh"`` with ``draws`` or ``seed`` run that many noise seeds.
    ``rest_hold``: every fidelity, drift and settle run's law behind the cell's rest hold
    (:class:`~ffn.runtime.RestHold`); a safety scenario runs its own composition.
    """
    if not isinstance(rest_hold, bool):
        raise ParameterError(f"rest_hold must be True or False, got {rest_hold!r}")
    chosen_robots = _chosen("robot", robots, suite_robots(), quick)
    chosen_scenarios = _scenarios(scenarios, quick)
    chosen_laws = tuple(dict.fromkeys(laws)) if laws else default_laws()
    _known("law", chosen_laws, LAWS)
    seeds = _draw_seeds(servo_profile, draws, seed)
    tasks = [
        Task(
            robot,
            law,
            scenario,
            cf,
            cd,
            cg,
            keep_traces,
            None,
            servo_profile,
            draw,
            rest_hold and not isinstance(scenario, SafetyScenario),
        )
        for robot in chosen_robots
        for law in chosen_laws
        for scenario in chosen_scenarios
        if not isinstance(scenario, SafetyScenario) or law in scenario.laws
        for cf, cd, cg in scenario.coefficients
        for draw in (seeds if not isinstance(scenario, SafetyScenario) else [None])
    ]
    tasks.sort(key=lambda t: -t.scenario.duration_s)  # long runs first: the pool ends evenly
    return tasks


def _draw_seeds(servo_profile: str, draws: int | None, seed: int | None) -> list[int | None]:
    """The profile seeds of each run; [None] for one run of a named profile as it is.

    ``random``: ``draws`` draws (default 1), seeds ``seed`` (default 0) on. ``typical`` and
    ``harsh``: with ``draws`` or ``seed``, that many noise seeds of the profile (its monitor
    noise, the only thing a seed changes there); with neither, the profile as it is (noise
    seed 0). ``matched`` has no noise and takes neither.
    """
    if servo_profile not in PROFILES:
        raise ParameterError(
            f"unknown servo profile {servo_profile!r}; known: {', '.join(PROFILES)}"
        )
    if draws is not None and (isinstance(draws, bool) or not isinstance(draws, int) or draws < 1):
        raise ParameterError(f"draws must be a whole number >= 1, got {draws!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ParameterError(f"seed must be a whole number >= 0, got {seed!r}")
    if servo_profile == "matched":
        if draws is not None or seed is not None:
            raise ParameterError(
                "--draws and --seed are for the typical, harsh (noise seeds) and random "
                f"(draws) profiles; matched has no noise (got draws={draws!r}, seed={seed!r})"
            )
        return [None]
    if servo_profile != "random" and draws is None and seed is None:
        return [None]
    first = 0 if seed is None else seed
    return [first + i for i in range(1 if draws is None else draws)]


def _chosen(
    what: str,
    asked: Sequence[str | _Record] | None,
    registry: tuple[_Record, ...],
    quick: bool,
) -> list[_Record]:
    """The records asked for by name or as records, without repeats; the registry's if None."""
    if not asked:
        return [r for r in registry if r.quick or not quick]
    by_name = {r.name: r for r in registry}
    _known(what, [a for a in asked if isinstance(a, str)], by_name)
    records = [by_name[a] if isinstance(a, str) else a for a in asked]
    return list(dict.fromkeys(records))


def _scenarios(
    asked: Sequence[str | Scenario | SafetyScenario] | None, quick: bool
) -> list[Scenario | SafetyScenario]:
    """The scenarios asked for, groups expanded, without repeats; the registry's if None."""
    if not asked:
        return [s for s in suite_scenarios() if s.quick or not quick]
    by_name: dict[str, Scenario | SafetyScenario] = {s.name: s for s in suite_scenarios()}
    by_name.update((s.name, s) for s in safety_scenarios())
    names = [a for a in asked if isinstance(a, str)]
    _known("scenario", [a for a in names if a not in SCENARIO_GROUPS], by_name, SCENARIO_GROUPS)
    records: list[Scenario | SafetyScenario] = []
    for a in asked:
        if isinstance(a, str) and a in SCENARIO_GROUPS:
            records.extend(SCENARIO_GROUPS[a])
        else:
            records.append(by_name[a] if isinstance(a, str) else a)
    return list(dict.fromkeys(records))


def _known(
    what: str,
    names: Iterable[str],
    known: Mapping[str, object],
    groups: Mapping[str, object] | None = None,
) -> None:
    for name in names:
        if name not in known:
            also = f"; groups: {', '.join(sorted(groups))}" if groups else ""
            raise ParameterError(
                f"unknown {what} {name!r} for ffn bench; known: {', '.join(sorted(known))}{also}"
            )


def in_registry_order(rows: Iterable[Row]) -> list[Row]:
    """``rows`` sorted by robot, law and scenario as the registry lists them, then cf, cd.

    The paper's law comes first, then the others in the law registry's order; a robot or
    scenario that is not in the registry comes after those that are.
    """
    robots = [r.name for r in suite_robots()]
    law_order = sorted(LAWS, key=lambda name: name != "paper")
    scenarios = [s.name for s in suite_scenarios()] + [s.name for s in safety_scenarios()]

    def place(names: list[str], name: str) -> int:
        return names.index(name) if name in names else len(names)

    return sorted(
        rows,
        key=lambda r: (
            place(robots, r.robot),
            place(law_order, r.law),
            place(scenarios, r.scenario),
            r.cf,
            r.cd,
        ),
    )
