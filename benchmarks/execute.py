"""Open against closed loop: simulated execution of plans at several placement-noise levels.

    python benchmarks/execute.py --set NAME=PLAN,PLAN,... [--set ...] [--levels 2,5,10] \
        [--trials 5] [--seed 0] [--param KEY=VALUE ...] [--out FILE.jsonl]

Every plan of every set is executed (:func:`stackplan.execute.execute_plan`) ``--trials``
times at each level (``L`` mm and ``L`` degrees of placement error), open loop and closed loop
(no observation noise), with the same seed, so both loops meet the same placement errors. The
closed loop re-plans with the contact planner, the plan's parameters replaced by the budget
(``--budget cheap``: :data:`BUDGET` and ``--param``; ``--budget plan``: the plan's own
parameters and ``--param``). Prints one row per set, level and
loop: the mean planned count, the mean count standing at the end, the standing rate (the
planned count stands), the share of trials standing at the planned count or one lower, and the
mean re-planning seconds per trial. ``--out`` writes one JSON line per plan, level and loop.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from stackplan.assets import load_object_set
from stackplan.cli.plan import parse_param
from stackplan.execute import ExecuteParams, execute_plan
from stackplan.fileio import atomic_write_text
from stackplan.planfile import load_plan

#: The closed loop's default re-planning budget: two resting poses, three yaws, three
#: finalists, no confirmation, ten towers searched (a few seconds a re-plan on one core).
BUDGET: dict[str, Any] = {
    "expansions": 10,
    "resting": 2,
    "yaws": 3,
    "finalists": 3,
    "confirm_trials": 0,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", action="append", required=True, metavar="NAME=PLAN,PLAN,...")
    parser.add_argument("--levels", default="2,5,10", help="noise levels, mm = degrees")
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--budget",
        choices=("cheap", "plan"),
        default="cheap",
        help="re-planning budget: cheap (BUDGET, updated by --param) or the plan's own",
    )
    parser.add_argument("--loops", default="open,closed", help="loops to run")
    parser.add_argument(
        "--judge", choices=("release", "settled"), default="release", help="what stands"
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    budget = {
        **(BUDGET if args.budget == "cheap" else {}),
        **dict(parse_param(t) for t in args.param),
    }
    levels = [float(v) for v in args.levels.split(",")]
    sets = []
    for text in args.set:
        name, _, paths = text.partition("=")
        sets.append((name, [Path(p) for p in paths.split(",") if p]))
    own = " the plan's own parameters updated with" if args.budget == "plan" else ""
    print(
        f"re-planning budget:{own} {json.dumps(budget)}, "
        f"judge {args.judge}; "
        f"{args.trials} trials, seed {args.seed}"
    )
    lines: list[str] = []
    rows = []
    started = time.perf_counter()
    for name, paths in sets:
        plans = [load_plan(p) for p in paths]
        object_sets = {}
        for plan in plans:
            if plan.objects_root not in object_sets:
                object_sets[plan.objects_root] = load_object_set(plan.objects_root)
        for level in levels:
            for loop in args.loops.split(","):
                params = ExecuteParams(
                    trials=args.trials,
                    noise_mm=level,
                    noise_deg=level,
                    loop=loop,
                    judge=args.judge,
                )
                reports = []
                for path, plan in zip(paths, plans, strict=True):
                    report = execute_plan(
                        plan,
                        object_sets[plan.objects_root],
                        params,
                        seed=args.seed,
                        replan_overrides=budget,
                        source=str(path),
                    )
                    reports.append(report)
                    data = report.to_dict()
                    data["plan"]["path"] = str(path)
                    data["set"] = name
                    lines.append(json.dumps(data))
                    if args.out is not None:
                        atomic_write_text(args.out, "\n".join(lines) + "\n")
                trials = [(r.planned, t) for r in reports for t in r.trials]
                row = (
                    name,
                    level,
                    loop,
                    float(np.mean([p for p, _ in trials])),
                    float(np.mean([t.standing for _, t in trials])),
                    float(np.mean([t.stands for _, t in trials])),
                    float(np.mean([t.standing >= p - 1 for p, t in trials])),
                    float(np.mean([t.replan_seconds for _, t in trials])),
                    len(trials),
                )
                rows.append(row)
                print(
                    f"  done {name} {level:g} {loop}: {row[4]:.2f} standing of {row[3]:.2f} "
                    f"({time.perf_counter() - started:.0f} s)",
                    flush=True,
                )
    print()
    print(
        "| set | noise mm/deg | loop | planned | mean standing | standing rate "
        "| planned or one lower | replan s/trial | trials |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, level, loop, planned, standing, rate, near, replan, n in rows:
        print(
            f"| {name} | {level:g}/{level:g} | {loop} | {planned:.2f} | {standing:.2f} "
            f"| {rate:.2f} | {near:.2f} | {replan:.1f} | {n} |"
        )
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
