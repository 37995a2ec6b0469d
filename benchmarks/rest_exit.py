"""How much the rest exit of noisy builds (``rest_speed_mm_s`` of
:func:`~stackplan.physics.build.build_stands`, which the ``contact`` planner's checks use)
saves, and how often it changes a verdict: every partial tower of the given plans is built
``--builds`` times with placement errors, once with verify's full settling times and once
moving on at rest, with the same errors both ways.

    python benchmarks/rest_exit.py OBJECTS_DIR PLAN.json [PLAN.json ...] [--builds 3]
        [--noise 2.5] [--rest-speed 1.0] [--seed 0]

It prints one table row per plans folder (the folder the plan files lie in: a sweep's
``PLANS/LABEL/CELL/``) and a total.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from stackplan.assets import load_object_set
from stackplan.errors import StackplanError
from stackplan.physics.build import BuildParams, build_stands, placement_errors
from stackplan.physics.world import SimParams
from stackplan.planfile import load_plan, resolve_plan_objects


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("objects", help="objects folder the plans were made from")
    parser.add_argument("plans", nargs="+", type=Path, help="plan files")
    parser.add_argument("--builds", type=int, default=3, help="noisy builds per partial tower")
    parser.add_argument("--noise", type=float, default=2.5, help="placement error, mm and deg")
    parser.add_argument("--rest-speed", type=float, default=1.0, help="rest speed, mm/s")
    parser.add_argument("--seed", type=int, default=0, help="seed of the placement errors")
    args = parser.parse_args()
    try:
        object_set = load_object_set(args.objects)
        plans = [(path, load_plan(path)) for path in args.plans]
        stones = [resolve_plan_objects(plan, object_set, source=str(path)) for path, plan in plans]
        if args.builds < 1 or args.noise < 0 or args.rest_speed <= 0:
            raise StackplanError("need --builds >= 1, --noise >= 0 and --rest-speed > 0")
        noisy = BuildParams(noise_mm=args.noise, noise_deg=args.noise, trials=args.builds)
    except StackplanError as exc:
        parser.exit(2, f"rest_exit: error: {exc}\n")
    rng = np.random.default_rng(args.seed)
    simulation = SimParams()
    # per folder: builds, same verdict, stands only in full, stands only with rest exit, s, s
    rows: dict[str, np.ndarray] = defaultdict(lambda: np.zeros(6))
    for (path, plan), objects in zip(plans, stones, strict=True):
        row = rows[str(path.parent)]
        for n in range(1, plan.count + 1):
            for _ in range(args.builds):
                errors = placement_errors(n, noisy, rng)
                tower, stones = plan.placements[:n], objects[:n]
                began = time.perf_counter()
                full = build_stands(tower, stones, noisy, simulation, errors=errors)
                middle = time.perf_counter()
                fast = build_stands(
                    tower, stones, noisy, simulation, errors=errors, rest_speed_mm_s=args.rest_speed
                )
                row += [1, full == fast, full and not fast, fast and not full, 0, 0]
                row[4:] += [middle - began, time.perf_counter() - middle]
    print(
        "| plans | builds | same verdict | stands only in full | stands only with rest exit "
        "| full s | rest exit s | time ratio |"
    )
    print("|---|---|---|---|---|---|---|---|")
    total = np.sum(list(rows.values()), axis=0)
    for name, row in [*rows.items(), ("all", total)]:
        builds, same, only_full, only_fast, full_s, fast_s = row
        print(
            f"| {name} | {builds:.0f} | {same:.0f} | {only_full:.0f} | {only_fast:.0f} "
            f"| {full_s:.1f} | {fast_s:.1f} | {fast_s / max(full_s, 1e-9):.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
