"""``ffn bench``: the benchmark suite, on a local pool or Dask."""

from __future__ import annotations

import argparse
import contextlib
import json
from typing import TYPE_CHECKING

from ffn.errors import ParameterError
from ffn.files import atomic_write_text
from ffn.files import check_outputs as _check_outputs

if TYPE_CHECKING:
    from ffn.bench import DaskExecutor


def _bench(args: argparse.Namespace) -> int:
    from ffn.bench import compare, plot_suite, run_suite, to_json, to_markdown
    from ffn.errors import ParameterError

    _check_outputs(args, files=("json", "markdown"), folders=("plots", "models"))
    baseline = None
    if args.baseline is not None:  # read first: a bad file fails before the runs
        try:
            baseline = json.loads(args.baseline.read_text())
        except (OSError, ValueError) as err:
            raise ParameterError(f"cannot read the baseline {args.baseline}: {err}") from err
        if not isinstance(baseline, dict) or not isinstance(baseline.get("results"), list):
            raise ParameterError(
                f"the baseline {args.baseline} is not an `ffn bench --json` document "
                "(it has no 'results' list)"
            )
    executor = _bench_executor(args)
    with contextlib.ExitStack() as stack:
        if executor is not None:  # one Dask cluster for the identification and the runs
            stack.enter_context(executor)
        result = run_suite(
            quick=args.quick,
            robots=args.robots,
            laws=args.laws,
            scenarios=args.scenarios,
            jobs=args.jobs if executor is None else None,
            keep_traces=args.plots is not None,
            estimates=args.estimates,
            model_dir=args.models,
            executor=executor,
            servo_profile=args.servo_profile,
            draws=args.draws,
            seed=args.seed,
            rest_hold=args.rest_hold,
        )
    table = to_markdown(result)
    print(table, end="")
    for path, text in ((args.json, None), (args.markdown, table)):
        if path is not None:
            atomic_write_text(path, text if text is not None else to_json(result))
            print(f"written: {path}")
    if baseline is not None:
        print(f"\nagainst {args.baseline}:")
        print(compare(baseline, result), end="")
    if args.plots is not None:
        paths = plot_suite(result, args.plots)
        print(f"plots: {', '.join(str(p) for p in paths)}")
    return 0


def _bench_executor(args: argparse.Namespace) -> DaskExecutor | None:
    """The Dask executor ``--executor dask`` asks for; None: the local pool."""
    if args.executor != "dask":
        if args.scheduler is not None:
            raise ParameterError(f"--scheduler {args.scheduler} needs --executor dask")
        return None
    from ffn.bench import DaskExecutor

    return DaskExecutor(args.jobs, address=args.scheduler)  # refuses --jobs with --scheduler
