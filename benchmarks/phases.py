"""Where a ``contact`` plan's time goes, phase by phase.

    python benchmarks/phases.py PLAN [PLAN ...]

Each saved ``contact`` plan is made again with its seed, objects and parameters (the plan must
come out the same: the table says whether it did), with a timer around each phase of the
search: the stones' shapes, the towers' geometry, the candidates (lattice search and statics
screen), the ranking (friction checks and rocking barriers), the finalists' builds, the
confirmations, and all physics settling together (the finalists' builds, the confirmations and
the search's own builds). One Markdown table is printed, a column per plan, in seconds and in
shares of the plan. Timers, not Python's profiler: its overhead falls on numpy's many small
calls and puts the geometry too high.
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict
from collections.abc import Callable

from stackplan.errors import StackplanError
from stackplan.physics.build import TowerBuild
from stackplan.planfile import Plan, load_plan, load_plan_object_set, resolve_plan_objects
from stackplan.planning import contact
from stackplan.planning.api import run_planner
from stackplan.planning.confirmation import Confirmations

#: (label, owner, attribute) of every phase timed; the owner's attribute is wrapped.
PHASES = (
    ("shapes", contact, "shape_of"),
    ("tower geometry", contact, "tower_of"),
    ("candidates", contact, "candidates"),
    ("ranking", contact, "rocking_ranked"),
    ("finalists' builds", contact.ContactPlanner, "_check"),
    ("confirmations", Confirmations, "holds"),
    ("all physics settling", TowerBuild, "settle"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("plans", nargs="+", metavar="PLAN")
    args = parser.parse_args()
    try:
        print(table([measure(path) for path in args.plans], args.plans))
    except StackplanError as exc:
        parser.exit(2, f"phases: error: {exc}\n")


def _timed(f: Callable, seconds: dict[str, float], label: str) -> Callable:
    @functools.wraps(f)
    def timed(*args, **kwargs):
        started = time.perf_counter()
        try:
            return f(*args, **kwargs)
        finally:
            seconds[label] += time.perf_counter() - started

    return timed


def measure(path: str) -> tuple[float, dict[str, float], bool]:
    """The plan's total seconds, the seconds of each phase, and whether the plan came out the
    same; StackplanError on a plan that is not a ``contact`` plan, or whose objects are missing
    or changed since it was made."""
    plan: Plan = load_plan(path)
    if plan.planner != "contact":
        raise StackplanError(f"{path}: a {plan.planner!r} plan; this needs a contact plan")
    considered = plan.extra.get("objects_considered") or [p.object_id for p in plan.placements]
    object_set = load_plan_object_set(plan, source=path)
    resolve_plan_objects(plan, object_set, source=path, ids=considered)  # none changed since
    seconds: dict[str, float] = defaultdict(float)
    originals = [(owner, name, getattr(owner, name)) for _, owner, name in PHASES]
    for label, owner, name in PHASES:
        setattr(owner, name, _timed(getattr(owner, name), seconds, label))
    try:
        started = time.perf_counter()
        again = run_planner(
            object_set,
            planner="contact",
            parameters=plan.parameters,
            seed=plan.seed,
            object_ids=considered,
        )
        total = time.perf_counter() - started
    finally:
        for owner, name, original in originals:
            setattr(owner, name, original)
    same = [(p.object_id, tuple(p.pose.position)) for p in again.placements] == [
        (p.object_id, tuple(p.pose.position)) for p in plan.placements
    ]
    return total, dict(seconds), same


def table(measured: list[tuple[float, dict[str, float], bool]], names: list[str]) -> str:
    """The Markdown table of :func:`measure`'s results, one column per plan."""
    lines = [
        "| phase | " + " | ".join(names) + " |",
        "|---|" + "---:|" * len(names),
        "| plan (s) | " + " | ".join(f"{total:.1f}" for total, _, _ in measured) + " |",
    ]
    for label, _, _ in PHASES:
        cells = [
            f"{seconds.get(label, 0.0):.1f} s ({100 * seconds.get(label, 0.0) / total:.0f} %)"
            for total, seconds, _ in measured
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| same plan | " + " | ".join("yes" if s else "no" for _, _, s in measured) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
