"""Re-plan one planner's runs of a benchmark sweep with changed parameters, verify each plan as
the sweep did, and print a table against the recorded runs: what a parameter does on the
benchmark's own draws (objects and seeds), without running the whole benchmark.

    python benchmarks/replan.py WORK/flat10.jsonl --objects WORK/slabs20 --planner verified \
        [--param KEY=VALUE ...] [--repeats 0,1,2] [--workers 2] [--trials 10] [--out FILE]

Each run is planned with the recorded run's planner, its recorded parameters updated by the
``--param`` given, its seed and its objects (``stackplan plan DIR --ids IDS --seed SEED``),
and verified with its verify seed at 2 mm / 2 degrees with ``--trials`` noisy builds (the
benchmark's settings). ``--out`` writes one JSON line per run (atomically). The development
sweeps of docs/planners.md that name this script come from it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from stackplan.errors import ParameterError, StackplanError
from stackplan.experiments.results import RunRecord, read_results
from stackplan.fileio import atomic_write_text
from stackplan.planning.registry import make_planner


def parse_param(text: str) -> tuple[str, Any]:
    """``KEY=VALUE``, the value as JSON where it parses, else a string (as ``stackplan plan``)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ParameterError(f"--param {text!r}: expected KEY=VALUE")
    try:
        return key.strip(), json.loads(value)
    except json.JSONDecodeError:
        return key.strip(), value


def replan(job: tuple[str, RunRecord, dict[str, Any], int]) -> dict[str, Any]:
    """Plan and verify one run; a process of the pool runs it."""
    from stackplan.assets import load_object_set
    from stackplan.planning.api import run_planner
    from stackplan.verify import VerifyParams, verify_plan

    objects_dir, record, changes, trials = job
    object_set = load_object_set(objects_dir)
    began = time.perf_counter()
    plan = run_planner(
        object_set,
        planner=record.planner_name,
        parameters={**record.parameters, **changes},
        seed=record.seed,
        object_ids=record.objects,
    )
    seconds = time.perf_counter() - began
    report = verify_plan(
        plan,
        [object_set.get(p.object_id) for p in plan.placements],
        VerifyParams(noise_mm=2.0, noise_deg=2.0, trials=trials),
        rng=record.verify_seed,
    )
    return {
        "repeat": record.repeat,
        "objects": list(record.objects),
        "seed": record.seed,
        "parameters": {**record.parameters, **changes},
        "placed": list(plan.object_ids),
        "count": plan.count,
        "stands": report.stands,
        "standing_rate": report.standing_rate,
        "planning_seconds": seconds,
        "confirmation": plan.extra.get("confirmation"),
        "recorded": {"count": record.count, "standing_rate": record.standing_rate},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a sweep's results file (WORK/NAME.jsonl)")
    parser.add_argument("--objects", type=Path, required=True, help="the sweep's objects set")
    parser.add_argument("--planner", required=True, help="the runs' planner label, as recorded")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--repeats", help="comma-separated repeats (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=10, help="noisy builds per plan")
    parser.add_argument("--out", type=Path, help="write the runs here (JSON lines)")
    args = parser.parse_args()
    try:
        changes = dict(parse_param(p) for p in args.param)
        if args.workers < 1 or args.trials < 1:
            raise ParameterError("--workers and --trials must be at least 1")
        records = sorted(
            (r for r in read_results(args.results) if r.planner == args.planner),
            key=lambda r: r.repeat,
        )
        if args.repeats:
            wanted = {int(x) for x in args.repeats.split(",")}
            records = [r for r in records if r.repeat in wanted]
        if not records:
            raise ParameterError(f"{args.results}: no runs of planner {args.planner!r} to re-plan")
        make_planner(records[0].planner_name, {**records[0].parameters, **changes})
        if not (args.objects / "objects.json").is_file():
            raise ParameterError(f"{args.objects}: not an objects set (no objects.json)")
    except (StackplanError, ValueError) as exc:
        parser.exit(2, f"replan: error: {exc}\n")
    began = time.perf_counter()
    jobs = [(str(args.objects), r, changes, args.trials) for r in records]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(replan, jobs))
    print(f"{args.planner} {changes or '(as recorded)'}, {time.perf_counter() - began:.0f} s")
    print("| repeat | recorded count | recorded rate | count | rate | searched | planning s |")
    print("|---|---|---|---|---|---|---|")
    for run in runs:
        searched = (run["confirmation"] or {}).get("searched", "")
        print(
            f"| {run['repeat']} | {run['recorded']['count']} | {run['recorded']['standing_rate']} "
            f"| {run['count']} | {run['standing_rate']} | {searched} "
            f"| {run['planning_seconds']:.1f} |"
        )
    counts = [run["count"] for run in runs]
    robust = sum((run["standing_rate"] or 0.0) >= 0.9 for run in runs)
    print(
        f"\ncounts {counts}: median {statistics.median(counts)}, mean "
        f"{statistics.mean(counts):.2f}; {robust} of {len(runs)} plans stand in >= 90 % of the "
        f"noisy builds; {statistics.mean(r['planning_seconds'] for r in runs):.1f} s per plan"
    )
    if args.out is not None:
        atomic_write_text(args.out, "".join(json.dumps(run) + "\n" for run in runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
