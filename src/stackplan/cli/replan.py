"""``stackplan replan OBJECTS_DIR --observed obs.json [--plan plan.json | --remaining IDS]
--out new.json``: plan the rest of a tower on top of the objects already placed, as observed.

The observation file (docs/execute.md, :mod:`stackplan.observation`) lists the placed objects
and their world poses; it is checked (no object deep inside another or the ground, the
observed tower stands in physics) before planning. The new plan is an ordinary plan file whose
first steps are the observed objects (``extra.observed``), so ``stackplan verify`` builds it.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path
from typing import Any

from stackplan.assets import load_object_set
from stackplan.cli.common import check_output_file
from stackplan.cli.plan import parse_param
from stackplan.errors import ParameterError, PlanFileError
from stackplan.execute import replan_parameters_of
from stackplan.observation import INTERSECTION_TOLERANCE_MM, check_observation, load_observation
from stackplan.physics.world import SimParams
from stackplan.planfile import load_plan, resolve_plan_objects, save_plan
from stackplan.planning.api import run_planner
from stackplan.planning.progress import TqdmProgress
from stackplan.planning.registry import make_planner
from stackplan.verify import simulation_from_plan

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replan",
        help="plan the rest of a tower on the objects already placed, as observed",
        description=(
            "Plan the rest of a tower with the contact planner, starting from the objects "
            "already placed at their observed poses (--observed, JSON in the world frame). "
            "--plan continues that plan (its objects, parameters, physics and seed); "
            "--remaining names the objects still to place; with neither, every other object "
            "of the set. The observation is checked first: an object deeper than "
            "--tolerance-mm inside another or the ground, or an observed tower that does not "
            "stand, is an error. Writes an ordinary plan file whose first steps are the "
            "observed objects (marked extra.observed)."
        ),
    )
    parser.add_argument("objects_dir", type=Path, help="preprocessed objects set (objects.json)")
    parser.add_argument(
        "--observed", type=Path, required=True, help="observation file (stackplan.observation)"
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--plan", type=Path, default=None, help="the plan to continue")
    which.add_argument(
        "--remaining", default=None, metavar="ID,ID,...", help="the objects still to place"
    )
    parser.add_argument("--out", type=Path, required=True, help="plan file to write (.json)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--seed", type=int, default=None, help="the run's seed (default: the plan's, else 0)"
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a contact planner parameter (VALUE as JSON), e.g. finalists=8; repeatable",
    )
    parser.add_argument(
        "--tolerance-mm",
        type=float,
        default=INTERSECTION_TOLERANCE_MM,
        help="deepest allowed overlap of observed objects, mm "
        f"(default: {INTERSECTION_TOLERANCE_MM:g})",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(func=run)


def _ids(text: str) -> list[str]:
    ids = [i.strip() for i in text.split(",") if i.strip()]
    if not ids:
        raise ParameterError("--remaining names no object")
    return ids


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    if args.tolerance_mm < 0:
        raise ParameterError(f"--tolerance-mm must be >= 0, got {args.tolerance_mm}")
    object_set = load_object_set(args.objects_dir)
    observed = load_observation(args.observed, object_set)
    observed_ids = [o.object_id for o in observed]
    parameters: dict[str, Any] = {}
    simulation = SimParams()
    seed = 0
    if args.plan is not None:
        plan = load_plan(args.plan)
        considered = [str(i) for i in plan.extra.get("objects_considered", plan.object_ids)]
        outside = [i for i in observed_ids if i not in considered]
        if outside:
            raise PlanFileError(
                f"{args.observed}: {', '.join(outside)} not among the objects of {args.plan}"
            )
        resolve_plan_objects(plan, object_set, source=str(args.plan), ids=considered)
        ids = considered
        parameters = replan_parameters_of(plan, source=str(args.plan))
        if plan.planner != "contact":
            log.warning(
                "%s: planned by %s; replanning with contact's defaults", args.plan, plan.planner
            )
        simulation = simulation_from_plan(plan, source=str(args.plan))
        seed = plan.seed
    elif args.remaining is not None:
        remaining = _ids(args.remaining)
        both = [i for i in remaining if i in observed_ids]
        if both:
            raise ParameterError(f"--remaining names observed object(s) {', '.join(both)}")
        ids = [*observed_ids, *remaining]
    else:
        ids = [*observed_ids, *(i for i in object_set.ids if i not in observed_ids)]
    for text in args.param:
        key, value = parse_param(text)
        parameters[key] = value
    if args.seed is not None:
        seed = args.seed
    make_planner("contact", parameters, simulation=simulation)  # its parameters, checked
    check_observation(
        observed,
        object_set.subset(observed_ids),
        simulation=simulation,
        tolerance_mm=args.tolerance_mm,
        source=str(args.observed),
    )
    # the inputs and parameters are checked; now the output
    check_output_file(out, overwrite=args.overwrite)
    with TqdmProgress(disable=True if args.no_progress else None) as progress:
        new = run_planner(
            object_set,
            planner="contact",
            parameters=parameters,
            seed=seed,
            object_ids=ids,
            simulation=simulation,
            progress=progress,
            observed=observed,
        )
    extra = {**new.extra, "observation": str(args.observed)}
    if args.plan is not None:
        extra["continues"] = str(args.plan)
    new = dataclasses.replace(new, extra=extra)
    save_plan(new, out)
    print(
        f"wrote {out}: {len(observed)} observed + {new.count - len(observed)} planned of "
        f"{len(ids) - len(observed)} remaining, height {new.height_m:.3f} m, "
        f"{new.planning_seconds:.1f} s (seed {new.seed}, {new.status.value})"
    )
    return 0
