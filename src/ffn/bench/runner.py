"""The whole suite: plan it, identify if asked, execute the runs, measure the figures."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path

from ffn.bench.execute import Executor, LocalExecutor
from ffn.bench.figures import measure_figures
from ffn.bench.plan import in_registry_order, plan
from ffn.bench.profile_runs import PROFILE_MODEL
from ffn.bench.records import (
    ESTIMATES,
    BenchRobot,
    Figures,
    Row,
    Scenario,
    SuiteResult,
    Task,
    Trace,
)
from ffn.bench.runs import identify_one, run_batch
from ffn.bench.suite import suite_robots
from ffn.errors import ConfigurationError, ParameterError
from ffn.progress import ProgressBar

__all__ = ["run_suite"]


def run_suite(
    *,
    quick: bool = False,
    robots: Sequence[str | BenchRobot] | None = None,
    laws: Sequence[str] | None = None,
    scenarios: Sequence[str | Scenario] | None = None,
    jobs: int | None = None,
    keep_traces: bool = False,
    figures: bool = True,
    progress: bool = True,
    estimates: str = "exact",
    model_dir: Path | None = None,
    executor: Executor | None = None,
    servo_profile: str = "matched",
    draws: int | None = None,
    seed: int | None = None,
    rest_hold: bool = False,
) -> SuiteResult:
    """Run the suite and measure its figures.

    Args:
        quick: the ``--quick`` suite when no robots or scenarios are named.
        robots: registry names or records (see :func:`~ffn.bench.plan.plan`).
        laws: law names; default :func:`~ffn.bench.plan.default_laws`.
        scenarios: registry names or records.
        jobs: worker processes of the default :class:`LocalExecutor` (os.cpu_count() if
            None; 1: in this process).
        keep_traces: keep thinned tip traces for :func:`~ffn.bench.report.plot_suite`.
        figures: measure the headline figures on the registry's 6-axis arm after the runs.
        progress: show progress on stderr (:mod:`ffn.progress`).
        estimates: ``"exact"`` (the simulator's truth) or ``"identified"``: each robot is
            first identified on its simulated arm (ffn.ident, no noise), its model saved in
            ``model_dir`` (a temporary folder if None), and the laws run on it.
        model_dir: where the identified models are kept.
        executor: where the runs happen; give it or ``jobs``, not both.
        servo_profile: the truth profile the fidelity runs' arms run (ffn.sim.profiles);
            off ``matched`` the model-free laws run on what commissioning measured there
            (:mod:`ffn.bench.profile_runs`).
        draws: for ``"random"``: how many draws of each run (seeds ``seed`` on); for
            ``"typical"`` and ``"harsh"``: how many noise seeds (:func:`~ffn.bench.plan.plan`).
        seed: the first draw's or noise seed (None: 0, and a named profile as it is).
        rest_hold: each law behind the cell's rest hold (:class:`~ffn.runtime.RestHold`).

    """
    executor = _executor(executor, jobs, estimates)
    tasks = plan(
        quick=quick,
        robots=robots,
        laws=laws,
        scenarios=scenarios,
        keep_traces=keep_traces,
        servo_profile=servo_profile,
        draws=draws,
        seed=seed,
        rest_hold=rest_hold,
    )
    start, load_start = time.perf_counter(), _load()
    with contextlib.ExitStack() as stack:
        tasks = _prepare_models(
            tasks, stack, model_dir, executor, progress, estimates, servo_profile
        )
        with ProgressBar("bench", len(tasks), enabled=progress) as bar:
            batches = executor.map(
                run_batch, _batches(tasks, executor.jobs), partial(_advance, bar)
            )
    results = [result for batch in batches for result in batch]
    rows = tuple(in_registry_order(row for row, _ in results))
    traces = {row.key: trace for row, trace in results if trace is not None}
    laws_run = tuple(dict.fromkeys(t.law for t in tasks))
    fig = _figures(laws_run) if figures else None
    wall = time.perf_counter() - start
    load_end = _load()
    load = None if load_start is None or load_end is None else (load_start, load_end)
    return SuiteResult(
        rows, fig, wall, executor.jobs, quick, laws_run, traces, load, estimates, rest_hold
    )


def _executor(executor: Executor | None, jobs: int | None, estimates: str) -> Executor:
    """The executor run_suite runs on (a local pool of ``jobs`` if None); its input checked."""
    if estimates not in ESTIMATES:
        raise ParameterError(f"unknown estimates {estimates!r}; known: {', '.join(ESTIMATES)}")
    if executor is None:
        return LocalExecutor((os.cpu_count() or 1) if jobs is None else jobs)
    if jobs is not None:
        raise ParameterError("give run_suite jobs or an executor, not both")
    return executor


def _batches(tasks: list[Task], jobs: int) -> list[tuple[Task, ...]]:
    """The tasks in the batches an executor hands out: the runs of one arm together.

    Off ``matched`` a run's law is built on what commissioning measured on its arm (the
    robot, profile and draw), cached per worker process (:mod:`ffn.bench.profile_runs`).
    Handed out one by one, the runs of one arm go to several workers, and each of them
    commissions it again. With at least two arms per worker, each arm's runs go to one
    worker as a batch; with fewer (a named profile on a robot or two) they go one by one,
    so that every worker has work.
    """
    groups: dict[object, list[Task]] = {}
    for i, task in enumerate(tasks):
        shared = task.servo_profile != "matched"
        key = (task.robot.name, task.servo_profile, task.draw_seed) if shared else i
        groups.setdefault(key, []).append(task)
    if len(groups) < 2 * jobs:
        return [(task,) for task in tasks]
    return [tuple(group) for group in groups.values()]


def _prepare_models(
    tasks: list[Task],
    stack: contextlib.ExitStack,
    model_dir: Path | None,
    executor: Executor,
    progress: bool,
    estimates: str,
    servo_profile: str,
) -> list[Task]:
    """The tasks with the identified models they need (identified first where missing)."""
    # a safety scenario may need a model identified on the arm whatever the estimates
    # (kept in model_dir as a cache: an arm already there is not identified again)
    if servo_profile != "matched" and estimates == "identified":
        # each arm of a profile is identified where it runs (ffn.bench.profile_runs)
        tasks = [dataclasses.replace(t, model_path=PROFILE_MODEL) for t in tasks]
    needed = (estimates == "identified" and servo_profile == "matched") or any(
        _needs_model(t) for t in tasks
    )
    if not needed:
        return tasks
    folder = model_dir
    if folder is None:
        folder = Path(stack.enter_context(tempfile.TemporaryDirectory()))
    return _with_models(tasks, folder, executor, progress, estimates != "identified")


def _with_models(
    tasks: list[Task], folder: Path, executor: Executor, progress: bool, only_needed: bool = False
) -> list[Task]:
    """Identify the robots of ``tasks`` into ``folder``; the tasks, each with its model.

    With ``only_needed``, only the tasks whose scenario needs a model get one, and a model
    already in ``folder`` is reused.
    """
    folder.mkdir(parents=True, exist_ok=True)
    chosen = [t for t in tasks if _needs_model(t)] if only_needed else tasks
    names = list(dict.fromkeys(t.robot.name for t in chosen))
    with ProgressBar("identify", len(names), enabled=progress) as bar:
        found = executor.map(
            partial(identify_one, folder=str(folder), reuse=only_needed),
            names,
            lambda r: bar.advance(f"identified {r[0]}"),
        )
    models = {name: path for name, path, _ in found}
    return [
        dataclasses.replace(t, model_path=models[t.robot.name]) if t in chosen else t for t in tasks
    ]


def _needs_model(task: Task) -> bool:
    """Whether the task's scenario needs a model identified on the arm (a safety one may)."""
    return bool(getattr(task.scenario, "needs_model", False))


def _figures(laws: tuple[str, ...]) -> Figures:
    six = [r for r in suite_robots() if r.six_axis]
    if not six:
        raise ConfigurationError("the suite registry names no six_axis robot for figures")
    return measure_figures(six[0].name, laws)


def _advance(bar: ProgressBar, done: list[tuple[Row, Trace | None]]) -> None:
    for row, _ in done:
        bar.advance(_label(row))


def _label(row: Row) -> str:
    return f"{row.robot} {row.law} {row.scenario}"


def _load() -> float | None:
    """The machine's 1-minute load average, where the system reports one."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None
