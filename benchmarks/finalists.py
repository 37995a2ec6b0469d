"""How robust each of the ``contact`` planner's finalists is, against what its rank says.

    python benchmarks/finalists.py PLAN [--base 1] [--finalists 24] [--trials 10]
        [--noise-mm 2] [--noise-deg 2]

On the first ``--base`` stones of a saved ``contact`` plan (as they rest in a nominal build),
the candidates of the next layer are made as the planner makes them, over the plan's objects
not yet placed and with the plan's parameters, and the first ``--finalists`` of them in rank
order that pass the friction screen, ranked again by their rocking barrier as the planner ranks
them, are built nominally as the planner checks them. Each one
that stands is then built from the ground up, with the base, in ``--trials`` builds with fresh
placement errors. One Markdown table is printed, in rank order, with each finalist's standing
rate, its rocking barrier (the least rise of a centre of mass, its rank) and its statics
numbers. A rank that put the robust ones first would
place them; how far down they are is what a better rank would gain.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from stackplan.errors import StackplanError
from stackplan.physics.build import placement_errors
from stackplan.planfile import (
    Placement,
    load_plan,
    load_plan_object_set,
    resolve_plan_objects,
)
from stackplan.planning.contact import ContactParams, ContactPlanner, _Node
from stackplan.planning.placement import (
    RANKED_PER_FINALIST,
    candidates,
    rocking_ranked,
    shape_of,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("plan")
    parser.add_argument("--base", type=int, default=1, help="stones of the plan kept below")
    parser.add_argument("--finalists", type=int, default=24)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--noise-mm", type=float, default=2.0)
    parser.add_argument("--noise-deg", type=float, default=2.0)
    args = parser.parse_args()
    try:
        measure(args)
    except StackplanError as exc:
        parser.exit(2, f"finalists: error: {exc}\n")


def measure(args: argparse.Namespace) -> None:
    """Print the table for the parsed ``args``; StackplanError on bad input."""
    if args.finalists < 1 or args.trials < 1:
        raise StackplanError("--finalists and --trials must be >= 1")
    plan = load_plan(args.plan)
    if plan.planner != "contact":
        raise StackplanError(f"{args.plan}: a {plan.planner!r} plan; this needs a contact plan")
    if not 0 <= args.base <= plan.count:
        raise StackplanError(
            f"--base must be between 0 and {plan.count} (the plan's stones), got {args.base}"
        )
    params = ContactParams(**plan.parameters)
    considered = plan.extra.get("objects_considered") or [p.object_id for p in plan.placements]
    object_set = load_plan_object_set(plan, source=args.plan)
    resolved = resolve_plan_objects(plan, object_set, source=args.plan, ids=considered)
    objects = {o.id: o for o in resolved}
    base = list(plan.placements[: args.base])
    # the confirmation's builds, with the placement errors asked for
    planner = ContactPlanner(
        dataclasses.replace(params, noise_mm=args.noise_mm, noise_deg=args.noise_deg)
    )
    rng = np.random.default_rng(plan.seed)
    shapes = {
        i: shape_of(o, resting=params.resting, yaws=params.yaws, rng=rng)
        for i, o in objects.items()
    }
    node = _Node([objects[p.object_id] for p in base], base, None)
    node.build = planner._build(node)
    tower = planner._tower(node, shapes)
    placed = {p.object_id for p in base}
    remaining = [shapes[i] for i in considered if i not in placed]
    found, _ = candidates(remaining, tower, per_orientation=params.per_orientation)
    print(
        "| rank | object | standing rate | rocking barrier (mm) | score (mm) | margin (mm) "
        "| own margin (mm) | future margin (mm) | support (cm^2) | tilt (deg) |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    rates = []
    count = RANKED_PER_FINALIST * params.finalists
    finalists = rocking_ranked(found, shapes, tower, count)[: args.finalists]
    for rank, candidate in enumerate(finalists, start=1):
        released = Placement(candidate.obj.id, candidate.pose, 0.0, 0.0, 0.0, {})
        rested = planner._try(node.build, released, candidate.obj)
        rate = "falls nominally"
        if rested is not None:
            steps = [*base, Placement(candidate.obj.id, rested, 0.0, 0.0, 0.0, {})]
            built = [objects[step.object_id] for step in steps]
            stood = sum(
                planner._standing(
                    steps,
                    built,
                    placement_errors(len(steps), planner.noise, np.random.default_rng(trial)),
                )
                == len(steps)
                for trial in range(args.trials)
            )
            rates.append(stood / args.trials)
            rate = f"{stood}/{args.trials}"
        e = candidate.extra
        print(
            f"| {rank} | {candidate.obj.id} | {rate} | {e['rise_mm']:.2f} "
            f"| {candidate.score * 1e3:.1f} "
            f"| {candidate.margin_m * 1e3:.1f} | {e['own_margin_mm']:.1f} "
            f"| {e['future_margin_mm']:.1f} "
            f"| {candidate.support_area_m2 * 1e4:.1f} | {e['tilt_deg']:.1f} |"
        )
    node.close()
    if rates:
        best = max(rates)
        print(
            f"\n{len(rates)} of {len(finalists)} finalists stand nominally; the first's standing "
            f"rate {rates[0]:.0%}, the best {best:.0%} (first at rank "
            f"{rates.index(best) + 1} of those that stand)."
        )


if __name__ == "__main__":
    main()
