"""Speed-up of the experiment process pool over one worker, on the same sweep and seeds.

Runs one small sweep of the paper's greedy planner once per worker count (each into its own
temporary results file, nothing resumed), then prints the wall time, the throughput, the speed-up
over the latest measurement with the first worker count (so ``1,2,1,2`` gives two pairs), and
whether the results are identical to the first run's (they must be: every run's subset and seeds
derive from the base seed, not from the worker that runs it).

    python benchmarks/experiment_pool.py --objects out/rocks30 --workers 1,2

The machine may be shared: the load average before and after each measurement is printed with
it, and "cores used" (the workers' CPU time over the wall time) shows how much of the machine the
workers actually got, so a measurement disturbed by other work can be recognised. Give a worker
count twice (``--workers 1,2,1,2``) to see the spread.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from stackplan.experiments.config import PlannerEntry, SweepConfig
from stackplan.experiments.executors import PoolExecutor, available_cores
from stackplan.experiments.runner import run_sweep

TIMING = (
    "planning_seconds",
    "verify_seconds",
    "wall_seconds",
    "cpu_seconds",
    "worker",
    "finished_at",
)


def comparable(records) -> list[dict]:
    rows = [{k: v for k, v in r.to_dict().items() if k not in TIMING} for r in records]
    return sorted(rows, key=lambda row: row["run_key"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="demo", help="objects folder, or 'demo'")
    parser.add_argument("--workers", default=f"1,{available_cores()}", help="worker counts")
    parser.add_argument("--n-objects", type=int, default=6, help="objects per run")
    parser.add_argument("--n-samples", type=int, default=5, help="samples per object")
    parser.add_argument("--repeats", type=int, default=8, help="runs")
    parser.add_argument("--seed", type=int, default=0, help="base seed")
    args = parser.parse_args()
    objects = args.objects if args.objects == "demo" else str(Path(args.objects).resolve())
    config = SweepConfig(
        name="bench",
        objects=objects,
        planners=(PlannerEntry("greedy", "greedy", {"n_samples": args.n_samples}),),
        n_objects=args.n_objects,
        repeats=args.repeats,
        base_seed=args.seed,
    )
    counts = [int(w) for w in args.workers.split(",")]
    rows = []
    reference = None
    with tempfile.TemporaryDirectory() as tmp:
        for index, workers in enumerate(counts):
            load_before = os.getloadavg()[0]
            usage = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu_before = usage.ru_utime + usage.ru_stime
            started = time.perf_counter()
            summary = run_sweep(
                config,
                results_path=Path(tmp) / f"{index}_w{workers}.jsonl",
                executor=PoolExecutor(workers),
                save_plans=False,
            )
            wall = time.perf_counter() - started
            usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # workers are joined by now
            cores_used = (usage.ru_utime + usage.ru_stime - cpu_before) / wall
            result = comparable(summary.records)
            reference = reference if reference is not None else result
            if workers == counts[0]:
                baseline = wall  # speed-ups are against the latest run with the first count
            rows.append(
                (
                    workers,
                    summary.ran,
                    wall,
                    60 * summary.ran / wall,
                    baseline / wall,
                    result == reference,
                    sum(r.planning_seconds for r in summary.records),
                    cores_used,
                    load_before,
                    os.getloadavg()[0],
                )
            )
    print(
        f"sweep: {args.repeats} runs of greedy, n_objects={args.n_objects}, "
        f"n_samples={args.n_samples}, base seed {args.seed}, objects {args.objects}; "
        f"{available_cores()} cores"
    )
    header = (
        "| workers | runs | wall (s) | runs/min | speed-up | identical | planning sum (s) "
        "| cores used | load before | load after |"
    )
    print(header)
    print("|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|")
    for w, n, wall, rate, speedup, same, planning, cores, before, after in rows:
        print(
            f"| {w} | {n} | {wall:.1f} | {rate:.2f} | {speedup:.2f} | {'yes' if same else 'NO'} "
            f"| {planning:.1f} | {cores:.2f} | {before:.1f} | {after:.1f} |"
        )


if __name__ == "__main__":
    main()
