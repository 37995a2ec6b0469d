"""How much the ``verified`` planner's pruning left out, and how close the bound came, read from
plan files (the benchmark's ``WORK/*.plans``, or any folder of plans).

    python benchmarks/prune_stats.py PLANS_DIR [PLANS_DIR ...]

Per planner (the folder a plan lies in, as the benchmark writes them): the candidates evaluated
and left out (``pruned``, counted at each layer's last visit), the ``below bound`` count (a
candidate that ranked below its bound: never expected), and over the placed steps the support
area ``A`` against the bound's area ``AREA_HEADROOM * min(S_c, S_top) / 2`` (largest, median).
The figures of "Pruning" in docs/planners.md come from this script on the benchmark's plans.
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path

from stackplan.errors import StackplanError
from stackplan.planning.planfile import Plan, load_plan, load_plan_objects
from stackplan.planning.verified import AREA_HEADROOM, half_hull_area


def pruning(plan: Plan) -> tuple[int, int, int]:
    """Candidates evaluated, left out (at each layer's last visit) and ranked below bound."""
    evaluated = below = left_out = 0
    open_layers: dict[int, int] = {}  # layer -> candidates left out at its latest visit
    for record in plan.trace:
        extra = record.extra or {}
        evaluated += record.candidates
        below += (extra.get("outcomes") or {}).get("below bound", 0)
        if not extra.get("revisit") and record.layer in open_layers:
            left_out += open_layers[record.layer]  # a new frame: the old one is done with
        open_layers[record.layer] = extra.get("pruned", 0)
    return evaluated, left_out + sum(open_layers.values()), below


def area_ratios(plan: Plan, source: str) -> list[float]:
    """Per placed step, its support area over the bound's area."""
    _, objects = load_plan_objects(plan, source=source)
    halves = [half_hull_area(obj) for obj in objects]
    ratios = []
    for i, step in enumerate(plan.placements):
        half = halves[i] if i == 0 else min(halves[i], halves[i - 1])
        ratios.append(step.support_area_m2 / (AREA_HEADROOM * half))
    return ratios


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+", type=Path, help="folders of plan files (searched)")
    args = parser.parse_args()
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])
    ratios: list[float] = []
    for folder in args.plans:
        if not folder.is_dir():
            parser.exit(2, f"prune_stats: error: {folder}: no such folder\n")
        paths = sorted(folder.rglob("*.json"))
        found = 0
        for path in paths:
            try:
                plan = load_plan(path)
            except StackplanError as exc:
                parser.exit(2, f"prune_stats: error: {exc}\n")
            if plan.planner != "verified":
                continue
            found += 1
            name = (
                path.parent.parent.name
                if path.parent.name.startswith("n_objects")
                else path.parent.name
            )
            for k, v in enumerate(pruning(plan)):
                totals[name][k] += v
            try:
                ratios += area_ratios(plan, str(path))
            except StackplanError as exc:
                parser.exit(2, f"prune_stats: error: {exc}\n")
        if not found:
            parser.exit(2, f"prune_stats: error: {folder}: no verified plan files\n")
    print("| planner | evaluated | drawn | share evaluated | below bound |")
    print("|---|---|---|---|---|")
    for name, (evaluated, left_out, below) in sorted(totals.items()):
        drawn = evaluated + left_out
        print(f"| {name} | {evaluated} | {drawn} | {100 * evaluated / drawn:.0f} % | {below} |")
    print(
        f"\nplaced steps: {len(ratios)}; support area / bound area: largest "
        f"{max(ratios):.2f}, median {statistics.median(ratios):.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
