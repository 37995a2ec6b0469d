"""``stackplan experiment``: run a parameter sweep, resumably, on a process pool or on Ray."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from stackplan.cli.common import add_command, progress_bar
from stackplan.errors import ConfigError, ParameterError
from stackplan.experiments.config import (
    DEMO_OBJECTS,
    SweepConfig,
    load_config,
    parse_assignment,
    ready_made_configs,
    with_overrides,
)
from stackplan.experiments.executors import EXECUTORS, available_cores, make_executor
from stackplan.experiments.report import format_table, shared_parameters, summarise
from stackplan.experiments.results import read_results
from stackplan.experiments.runner import (
    SweepProgress,
    check_planners,
    default_results_path,
    finished_runs,
    plan_runs,
    resolve_objects,
    run_sweep,
)
from stackplan.text import plural


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "experiment",
        help="run a sweep of planner runs (the paper's Fig. 3 / Fig. 4 and your own)",
        description=(
            "Run every cell of a sweep REPEATS times for each planner, appending each finished "
            "run to a JSON-lines results file at once. Running the same command again resumes: "
            "finished runs are skipped. Each run's object subset and seeds derive from the base "
            "seed, its cell and its repeat index, so planners are compared on the same subsets "
            "and seeds. Ready-made configs: " + ", ".join(ready_made_configs()) + "."
        ),
    )
    parser.add_argument(
        "config",
        nargs="?",
        help="a TOML sweep config or a ready-made name (fig3, fig4); without it, flags "
        "describe the sweep (--objects is then required)",
    )
    sweep = parser.add_argument_group("the sweep (each flag overrides the config)")
    sweep.add_argument(
        "--objects", help="objects folder written by `stackplan preprocess`, or 'demo'"
    )
    sweep.add_argument("--name", help="sweep name (default: the config's, or 'sweep')")
    sweep.add_argument(
        "--planner",
        action="append",
        metavar="NAME|LABEL=NAME",
        help="a planner to run (repeat for several); replaces the config's list",
    )
    sweep.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a fixed planner parameter, for every planner (repeatable)",
    )
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis: n_objects or a planner parameter (repeatable; replaces that axis)",
    )
    sweep.add_argument(
        "--n-objects", type=int, help="objects drawn per run (removes an n_objects axis)"
    )
    sweep.add_argument("--repeats", type=int, help="runs per cell and planner")
    sweep.add_argument("--seed", type=int, help="base seed of the sweep")
    where = parser.add_argument_group("where results go and runs execute")
    where.add_argument("--out", type=Path, help="results file (default: results/<name>.jsonl)")
    where.add_argument("--executor", choices=EXECUTORS, default="pool", help="default: pool")
    where.add_argument(
        "--workers",
        type=int,
        help=f"pool worker processes, or Ray tasks in flight (default: one per core, here "
        f"{available_cores()}; on Ray the cluster's CPUs)",
    )
    where.add_argument("--address", help="Ray cluster address (with --executor ray)")
    where.add_argument("--no-plans", action="store_true", help="do not save each run's plan file")
    where.add_argument(
        "--overwrite", action="store_true", help="delete the results file and start over"
    )
    where.add_argument(
        "--keep-going",
        action="store_true",
        help="carry on after a failed run (it runs again next time); default: stop",
    )
    where.add_argument(
        "--dry-run", action="store_true", help="list the runs, their seeds and subsets; run nothing"
    )
    parser.set_defaults(func=run)


def build_config(args: argparse.Namespace) -> SweepConfig:
    """The sweep of a config file (if given) with the flags applied."""
    if args.config:
        config = load_config(args.config)
    else:
        if not args.objects:
            raise ConfigError(
                "flags: give a config file or --objects (an objects folder or 'demo')"
            )
        config = SweepConfig(name=args.name or "sweep", objects=args.objects, repeats=10)
    grid = dict(parse_assignment(text, flag="--grid") for text in args.grid)
    parameters = {}
    for text in args.param:
        key, values = parse_assignment(text, flag="--param")
        if len(values) != 1:
            raise ConfigError(f"--param {text!r}: one value only (use --grid for several)")
        parameters[key] = values[0]
    return with_overrides(
        config,
        name=args.name,
        objects=args.objects,
        planners=args.planner,
        parameters=parameters,
        grid=grid,
        n_objects=args.n_objects,
        repeats=args.repeats,
        base_seed=args.seed,
    )


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    if args.address and args.executor != "ray":
        raise ParameterError("--address needs --executor ray")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    config = build_config(args)
    results_path = args.out or default_results_path(config)
    if args.dry_run:
        return _dry_run(config, results_path)

    bar = None

    def progress(state: SweepProgress) -> None:
        nonlocal bar
        if bar is None:  # opened at the first report: errors found first print alone
            bar = progress_bar(
                total=state.total,
                initial=state.skipped,
                desc=config.name,
                unit="run",
                smoothing=0.0,
                leave=True,
            )
        bar.n = state.skipped + state.done + state.failed
        counts = {"running": state.running, "left": state.left, "failed": state.failed}
        bar.set_postfix(counts, refresh=False)
        bar.refresh()

    executor = make_executor(args.executor, workers=args.workers, address=args.address)
    # a `kill` (SIGTERM) stops the sweep as Ctrl-C does: workers end, finished runs are kept
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = run_sweep(
            config,
            results_path=results_path,
            executor=executor,
            save_plans=not args.no_plans,
            overwrite=args.overwrite,
            keep_going=args.keep_going,
            progress=progress,
        )
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if bar is not None:
            bar.close()
    slots = plural(summary.slots, "slot")
    where = f"{summary.executor} ({slots})" if summary.ran else "nothing to run"
    print(
        f"{config.name}: {plural(summary.total, 'run')}, {summary.skipped} finished before, "
        f"{summary.ran} ran now in {summary.wall_seconds:.1f} s on {where} "
        f"-> {summary.results_path}"
    )
    if summary.records:
        print()
        records = summary.records
        print(format_table(summarise(records), parameters=shared_parameters(records)), end="")
    if summary.failures:
        first = summary.failures[0]
        print(
            f"stackplan: {plural(len(summary.failures), 'run')} failed (first: {first.run_key}: "
            f"{first.kind}: {first.message}); run the command again to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


def _dry_run(config: SweepConfig, results_path: Path) -> int:
    object_set = resolve_objects(config)
    check_planners(config)
    tasks = plan_runs(config, object_set)
    records = read_results(results_path) if results_path.is_file() else []
    finished = finished_runs(tasks, records, results_path)
    objects = "demo stones" if config.objects == DEMO_OBJECTS else config.objects
    print(
        f"{config.name}: {plural(len(tasks), 'run')} on {objects} "
        f"({plural(len(object_set), 'object')}), "
        f"{len(finished)} already in {results_path}"
    )
    for task in tasks:
        state = "done" if task.run_key in finished else "todo"
        print(f"{state}  {task.run_key}  seed={task.seed}  objects={','.join(task.object_ids)}")
    return 0
