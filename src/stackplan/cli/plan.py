"""``stackplan plan OBJECTS_DIR --out plan.json``: plan a tower and write the plan file."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

import numpy as np

from stackplan.assets import load_object_set
from stackplan.cli.common import (
    add_command,
    check_output_file,
    field_names,
    parse_key_value,
    split_key_values,
)
from stackplan.physics.world import SimParams
from stackplan.planfile import Plan, Status, save_plan
from stackplan.planning.api import run_planner, select_objects
from stackplan.planning.confirmation import plan_builds
from stackplan.planning.contact import ContactParams
from stackplan.planning.paper import PaperParams
from stackplan.planning.progress import TqdmProgress
from stackplan.planning.registry import DEFAULT_PLANNER, make_planner, planner_names
from stackplan.text import plural

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "plan",
        help="plan a tower and write the plan file",
        usage="%(prog)s [-h] OBJECTS_DIR --out PLAN.json [options]",
        description=(
            "Plan the tallest tower of the objects in OBJECTS_DIR (a preprocessed objects set) "
            "and write a JSON plan: the objects in order, their target poses, every parameter "
            "and the seed. The same inputs and seed give the same plan."
        ),
        epilog="Every parameter, its default and its meaning: docs/parameters.md.",
    )
    parser.add_argument(
        "objects_dir",
        metavar="OBJECTS_DIR",
        type=Path,
        help="preprocessed objects set (objects.json)",
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="PLAN.json", help="plan file to write"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--planner",
        choices=planner_names(),
        default=DEFAULT_PLANNER,
        help=f"search strategy (default: {DEFAULT_PLANNER})",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--objects", type=int, default=None, metavar="K", help="K objects drawn with the seed"
    )
    which.add_argument(
        "--ids", default=None, metavar="ID,...", help="exactly these objects, in this order"
    )
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (default: 0)")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a planner parameter (VALUE as JSON, else text); repeatable; keys below",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument_group(
        f"the default planner (--planner {DEFAULT_PLANNER})",
        "Keys of --param: " + ", ".join(field_names(ContactParams)) + ".",
    )
    paper = parser.add_argument_group(
        "the paper's planner (--planner greedy)",
        "Keys of --param: " + ", ".join(_paper_keys()) + ".",
    )
    default_samples = PaperParams().n_samples
    paper.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help=f"random poses per object and layer (default: {default_samples})",
    )
    simulation = parser.add_argument_group(
        "simulation", "Keys: " + ", ".join(field_names(SimParams)) + "."
    )
    simulation.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a physics parameter of every planner; repeatable",
    )
    parser.set_defaults(func=run)


def _paper_keys() -> list[str]:
    return [name for name in field_names(PaperParams) if name != "n_samples"]


def parse_param(text: str) -> tuple[str, Any]:
    """``--param KEY=VALUE`` as (key, value): the value as JSON where it parses, else the
    string; dashes in the key become underscores."""
    return parse_key_value(text, flag="--param")


def planner_parameters(args: argparse.Namespace) -> dict[str, Any]:
    """The planner parameters given on the command line (only those given)."""
    parameters: dict[str, Any] = {}
    if args.samples is not None:
        parameters["n_samples"] = args.samples
    for text in args.param:
        key, value = parse_param(text)
        parameters[key] = value
    return parameters


def simulation_parameters(args: argparse.Namespace) -> SimParams:
    """The physics parameters of ``--sim KEY=VALUE`` (defaults for the others)."""
    values = split_key_values(args.sim, {"simulation": SimParams}, flag="--sim")["simulation"]
    return SimParams(**values)


#: Why a search stopped, in words (after "stopped: ").
STOP_REASONS = {
    Status.ALL_PLACED: "every object was placed",
    Status.NO_VALID_CANDIDATE: "no remaining object had a placement that stands",
    Status.LIMIT_REACHED: "a layer, time or evaluation limit was reached",
}


def outcome_lines(plan: Plan) -> list[str]:
    """Why the search stopped, in words, and for ``contact`` (its ``extra.search``) how far it
    climbed against what its confirmations kept."""
    if plan.status is Status.LIMIT_REACHED and plan.parameters.get("max_layers"):
        reason = f"the layer limit was reached (max_layers={plan.parameters['max_layers']})"
    elif plan.status is Status.LIMIT_REACHED and plan.parameters.get("expansions"):
        reason = f"the search's budget was spent (expansions={plan.parameters['expansions']})"
    else:
        reason = STOP_REASONS[plan.status]
    lines = [f"stopped: {reason}"]
    search = plan.extra.get("search")
    if search:
        trials = int(plan.parameters.get("confirm_trials", 0))
        check = "a nominal build"
        if trials:
            check += (
                f" and 9 in 10 of {plan_builds(trials)} or more builds with "
                f"{plan.parameters.get('noise_mm', 0):g} mm, "
                f"{plan.parameters.get('noise_deg', 0):g} deg placement errors"
            )
        lines.append(
            f"searched {plural(int(search['expansions']), 'tower')}, "
            f"up to {plural(int(search['deepest']), 'object')} high; "
            f"the tallest that held in its confirmations ({check}) has {plan.count}"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    # parameters, then inputs, then outputs: each error is reported before the next is looked at
    parameters = planner_parameters(args)
    simulation = simulation_parameters(args)
    make_planner(args.planner, parameters, simulation=simulation)
    object_set = load_object_set(args.objects_dir)
    ids = None
    if args.ids is not None:
        ids = [i.strip() for i in args.ids.split(",") if i.strip()]
    # the selection checked now (run_planner draws the real subset from the seed)
    select_objects(object_set, object_ids=ids, n_objects=args.objects, rng=np.random.default_rng(0))
    out: Path = args.out
    check_output_file(out, overwrite=args.overwrite)
    with TqdmProgress(disable=True if args.no_progress else None) as progress:
        plan = run_planner(
            object_set,
            planner=args.planner,
            parameters=parameters,
            seed=args.seed,
            object_ids=ids,
            n_objects=args.objects,
            simulation=simulation,
            progress=progress,
        )
    save_plan(plan, out)
    considered = len(plan.object_hashes)
    print(
        f"wrote {out}: {plan.count} of {plural(considered, 'object')} stacked, "
        f"height {plan.height_m:.3f} m, {plan.planning_seconds:.1f} s "
        f"({plan.planner}, seed {plan.seed})"
    )
    for line in outcome_lines(plan):
        print(f"  {line}")
    return 0
