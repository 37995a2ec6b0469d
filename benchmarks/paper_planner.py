"""The paper's planner in its own configuration: tower counts, standing rate and planning time.

Runs ``stackplan plan`` (the greedy planner, 10 samples per object unless told otherwise) once
per seed on an objects set, verifies every plan as ``stackplan verify`` does (nominal, and with
placement noise if asked), and prints one row per run and a summary. Serial, one core.

    python benchmarks/paper_planner.py OBJECTS_DIR [--runs 10] [--samples 10] [--objects K]
        [--noise-mm 2 --noise-deg 2 --trials 10] [--param KEY=VALUE ...] [--out results.json]

Make a generated 10-rock set first::

    stackplan rocks rocks10.obj --count 10 --seed 1
    stackplan preprocess rocks10.obj --out rocks10
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from stackplan.assets import load_object_set
from stackplan.fileio import atomic_write_json
from stackplan.physics.build import BuildParams
from stackplan.planfile import resolve_plan_objects
from stackplan.planning.api import run_planner
from stackplan.verify import verify_plan


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("objects_dir", type=Path)
    parser.add_argument("--runs", type=int, default=10, help="seeds 0 .. runs-1")
    parser.add_argument("--samples", type=int, default=10, help="samples per object (paper: 10)")
    parser.add_argument("--objects", type=int, default=None, help="objects per run (all)")
    parser.add_argument("--noise-mm", type=float, default=0.0)
    parser.add_argument("--noise-deg", type=float, default=0.0)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE", help="PaperParams field"
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the rows as JSON")
    args = parser.parse_args()

    parameters = {"n_samples": args.samples}
    for text in args.param:
        key, _, value = text.partition("=")
        try:
            parameters[key] = json.loads(value)
        except json.JSONDecodeError:
            parameters[key] = value
    object_set = load_object_set(args.objects_dir)
    n_objects = args.objects if args.objects is not None else len(object_set)
    noisy = args.noise_mm > 0 or args.noise_deg > 0
    verify_params = BuildParams(
        noise_mm=args.noise_mm, noise_deg=args.noise_deg, trials=args.trials
    )
    rows = []
    header = f"{'seed':>4} {'count':>5} {'height_m':>8} {'plan_s':>7} {'stands':>6}"
    header += f" {'standing_rate':>13}" if noisy else ""
    print(
        f"{object_set.root}: {len(object_set)} objects, {n_objects} per run, "
        f"{args.samples} samples per object, greedy (paper) planner"
    )
    print(header)
    wall = time.perf_counter()
    for seed in range(args.runs):
        plan = run_planner(
            object_set, planner="greedy", parameters=parameters, seed=seed, n_objects=n_objects
        )
        objects = resolve_plan_objects(plan, object_set)
        nominal = verify_plan(plan, objects, BuildParams())
        rate = None
        if noisy and plan.count:
            rate = verify_plan(plan, objects, verify_params, rng=seed).standing_rate
        row = {
            "seed": seed,
            "count": plan.count,
            "order": list(plan.object_ids),
            "height_m": plan.height_m,
            "planning_seconds": plan.planning_seconds,
            "stands": nominal.stands,
            "standing_rate": rate,
        }
        rows.append(row)
        line = (
            f"{seed:>4} {plan.count:>5} {plan.height_m:>8.3f} {plan.planning_seconds:>7.1f} "
            f"{nominal.stands!s:>6}"
        )
        line += f" {rate if rate is not None else float('nan'):>13.2f}" if noisy else ""
        print(line, flush=True)
    counts = [r["count"] for r in rows]
    seconds = [r["planning_seconds"] for r in rows]
    stands = sum(r["stands"] for r in rows) / len(rows)
    print(
        f"counts {counts}: mean {statistics.mean(counts):.2f}, median {statistics.median(counts)}, "
        f"min {min(counts)}, max {max(counts)}; standing {stands:.0%}; planning time per run "
        f"mean {statistics.mean(seconds):.1f} s, median {statistics.median(seconds):.1f} s, "
        f"max {max(seconds):.1f} s; wall {time.perf_counter() - wall:.0f} s"
    )
    if args.out:
        atomic_write_json(
            args.out, {"objects": str(object_set.root), "parameters": parameters, "rows": rows}
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
