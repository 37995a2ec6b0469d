"""Re-plan one planner's runs of a benchmark sweep with changed parameters, verify each plan as
the sweep did, and print a table against the recorded runs: what a parameter does on the
benchmark's own draws (objects and seeds), without running the whole benchmark.

    python benchmarks/replan.py WORK/NAME.jsonl --objects OBJECTS_DIR --planner contact \
        [--param KEY=VALUE ...] [--repeats 0,1,2] [--workers 2] [--trials 10] [--out FILE]

Each run is planned with the recorded run's planner, its recorded parameters updated by the
``--param`` given, its seed and its objects (``stackplan plan DIR --ids IDS --seed SEED``),
and verified with its verify seed at 2 mm / 2 degrees with ``--trials`` noisy builds (the
benchmark's settings). The table says whether each plan has exactly the recorded plan file's
steps. ``--out`` writes one JSON line per run (atomically).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from stackplan.assets import load_object_set
from stackplan.cli.plan import parse_param
from stackplan.errors import ParameterError, StackplanError
from stackplan.experiments.results import RunRecord, read_results
from stackplan.fileio import atomic_write_text
from stackplan.planfile import Plan, load_plan
from stackplan.planning.registry import make_planner


def same_steps(a: Plan, b: Plan) -> bool:
    """Do two plans place the same objects at exactly the same poses?"""
    return a.object_ids == b.object_ids and all(
        np.array_equal(x.pose.position, y.pose.position)
        and np.array_equal(x.pose.quaternion_xyzw, y.pose.quaternion_xyzw)
        for x, y in zip(a.placements, b.placements, strict=True)
    )


def replan(job: tuple[str, RunRecord, dict[str, Any], int, str | None]) -> dict[str, Any]:
    """Plan and verify one run; a process of the pool runs it."""
    from stackplan.physics.build import BuildParams
    from stackplan.planning.api import run_planner
    from stackplan.verify import verify_plan

    objects_dir, record, changes, trials, recorded_plan = job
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
        BuildParams(noise_mm=2.0, noise_deg=2.0, trials=trials),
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
        "search": plan.extra.get("search"),
        "same_steps": None if recorded_plan is None else same_steps(plan, load_plan(recorded_plan)),
        "recorded": {"count": record.count, "standing_rate": record.standing_rate},
    }


def _existing(path: Path | None) -> str | None:
    return str(path) if path is not None and path.is_file() else None


def _yes_no(value: bool | None) -> str:
    return "" if value is None else "yes" if value else "no"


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
            try:
                wanted = {int(x) for x in args.repeats.split(",")}
            except ValueError:
                raise ParameterError(
                    f"--repeats {args.repeats!r}: expected comma-separated integers"
                ) from None
            records = [r for r in records if r.repeat in wanted]
        if not records:
            raise ParameterError(f"{args.results}: no runs of planner {args.planner!r} to re-plan")
        make_planner(records[0].planner_name, {**records[0].parameters, **changes})
        load_object_set(args.objects)  # a bad folder fails here, not in every worker
    except (StackplanError, ValueError) as exc:
        parser.exit(2, f"replan: error: {exc}\n")
    began = time.perf_counter()
    plans = {r.run_key: args.results.parent / r.plan_file for r in records if r.plan_file}
    jobs = [
        (str(args.objects), r, changes, args.trials, _existing(plans.get(r.run_key)))
        for r in records
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(replan, jobs))
    print(f"{args.planner} {changes or '(as recorded)'}, {time.perf_counter() - began:.0f} s")
    print(
        "| repeat | recorded count | recorded rate | count | rate | climbed to | same steps "
        "as recorded | planning s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for run in runs:
        searched = (run["search"] or {}).get("deepest", "")
        print(
            f"| {run['repeat']} | {run['recorded']['count']} | {run['recorded']['standing_rate']} "
            f"| {run['count']} | {run['standing_rate']} | {searched} "
            f"| {_yes_no(run['same_steps'])} | {run['planning_seconds']:.1f} |"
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
