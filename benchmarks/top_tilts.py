"""How level the tops of planned towers are: for every placed object of each plan file, the
tilt of its flattest, widest top patch at its target pose (``planning/resting.py``'s
``top_patch``), and over all plans the median and largest tilt per layer.

    python benchmarks/top_tilts.py PLAN_OR_FOLDER [PLAN_OR_FOLDER ...]

A folder is searched for plan files (the benchmark's ``WORK/flat10.plans/verified``, say).
The tapers of slabs placed at random yaws add up layer by layer; the ``level`` setting of the
``verified`` planner turns each against the tilt below (docs/planners.md, "Flat stones").
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np

from stackplan.errors import StackplanError
from stackplan.planning.planfile import load_plan, load_plan_objects
from stackplan.planning.resting import top_patch


def plan_files(paths: list[Path]) -> list[Path]:
    """The plan files named, and those under the folders named (sorted)."""
    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            found += sorted(path.rglob("*.json"))
        elif path.is_file():
            found.append(path)
        else:
            raise StackplanError(f"{path}: no such plan file or folder")
    if not found:
        raise StackplanError(f"{', '.join(map(str, paths))}: no plan files")
    return found


def print_layer_table(by_layer: dict[int, list[float]], counted: str, measured: str) -> None:
    """A Markdown table of ``by_layer``'s values: per layer, how many, the median, the largest."""
    print(f"\n| layer | {counted} | median {measured} | largest |")
    print("|---|---|---|---|")
    for layer in sorted(by_layer):
        values = by_layer[layer]
        print(f"| {layer} | {len(values)} | {statistics.median(values):.1f} | {max(values):.1f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+", type=Path, help="plan files or folders of them")
    args = parser.parse_args()
    by_layer: dict[int, list[float]] = defaultdict(list)
    try:
        for path in plan_files(args.plans):
            plan = load_plan(path)
            _, objects = load_plan_objects(plan, source=str(path))
            tilts = []
            for layer, (step, obj) in enumerate(zip(plan.placements, objects, strict=True)):
                hull = np.asarray(obj.load_mesh().convex_hull.vertices)
                tilt = float(np.degrees(top_patch(step.pose.rotation.apply(hull)).tilt_rad))
                tilts.append(tilt)
                by_layer[layer].append(tilt)
            print(f"{path}: " + " ".join(f"{t:.1f}" for t in tilts))
    except StackplanError as exc:
        parser.exit(2, f"top_tilts: error: {exc}\n")
    print_layer_table(by_layer, "plans", "top tilt, deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
