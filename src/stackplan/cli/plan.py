"""``stackplan plan OBJECTS_DIR --out plan.json``: plan a tower and write the plan file."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path
from typing import Any

from stackplan.assets import load_object_set
from stackplan.cli.common import add_dataclass_arguments, dataclass_from_args
from stackplan.errors import ParameterError
from stackplan.physics.world import SimParams
from stackplan.planfile import save_plan
from stackplan.planning.api import run_planner
from stackplan.planning.paper import PaperParams
from stackplan.planning.progress import TqdmProgress
from stackplan.planning.registry import DEFAULT_PLANNER, planner_names

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="plan a tower and write the plan file",
        description=(
            "Plan the tallest tower of the objects in OBJECTS_DIR (a preprocessed objects set) "
            "and write a versioned JSON plan: the ordered objects with their target poses, "
            "every parameter and the seed. The same inputs and seed give the same plan."
        ),
    )
    parser.add_argument("objects_dir", type=Path, help="preprocessed objects set (objects.json)")
    parser.add_argument("--out", type=Path, required=True, help="plan file to write (.json)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--planner",
        choices=planner_names(),
        default=DEFAULT_PLANNER,
        help=f"search strategy (default: {DEFAULT_PLANNER})",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--objects",
        type=int,
        default=None,
        metavar="K",
        help="plan with K objects drawn from the set with the seed (default: all)",
    )
    which.add_argument(
        "--ids",
        default=None,
        metavar="ID,ID,...",
        help="plan with exactly these objects, in this order",
    )
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (default: 0)")
    parser.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="--planner greedy: random poses per object and layer (paper: 10)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=(
            "a planner parameter (VALUE as JSON, else a string), e.g. finalists=8; repeatable "
            "(contact's parameters: docs/planners.md)"
        ),
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    paper = parser.add_argument_group(
        "parameters of the paper's planner (--planner greedy only); see "
        "docs/paper-interpretation.md"
    )
    add_dataclass_arguments(paper, PaperParams, exclude=("n_samples",))  # that one is --samples
    add_dataclass_arguments(parser.add_argument_group("simulation"), SimParams, prefix="sim_")
    parser.set_defaults(func=run)


def parse_param(text: str) -> tuple[str, Any]:
    """``--param KEY=VALUE`` as (key, value): the value as JSON where it parses, else the
    string; dashes in the key become underscores."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ParameterError(f"--param {text!r}: expected KEY=VALUE")
    try:
        parsed: Any = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key.strip().replace("-", "_"), parsed


def planner_parameters(args: argparse.Namespace) -> dict[str, Any]:
    """The planner parameters given on the command line (only those given)."""
    parameters: dict[str, Any] = {}
    for field in dataclasses.fields(PaperParams):
        if field.name == "n_samples":
            continue
        value = getattr(args, field.name, None)
        if value is not None:
            parameters[field.name] = value
    if args.samples is not None:
        parameters["n_samples"] = args.samples
    for text in args.param:
        key, value = parse_param(text)
        parameters[key] = value
    return parameters


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    if out.exists() and not args.overwrite:
        raise ParameterError(f"{out}: exists; pass --overwrite to replace it")
    if out.exists() and out.is_dir():
        raise ParameterError(f"{out}: is a folder; --out must name a file")
    object_set = load_object_set(args.objects_dir)
    simulation = dataclass_from_args(SimParams, args, prefix="sim_")
    ids = None
    if args.ids is not None:
        ids = [i.strip() for i in args.ids.split(",") if i.strip()]
    with TqdmProgress(disable=args.no_progress) as progress:
        plan = run_planner(
            object_set,
            planner=args.planner,
            parameters=planner_parameters(args),
            seed=args.seed,
            object_ids=ids,
            n_objects=args.objects,
            simulation=simulation,
            progress=progress,
        )
    save_plan(plan, out)
    considered = len(plan.object_hashes)
    print(
        f"wrote {out}: {plan.count} of {considered} objects stacked, height {plan.height_m:.3f} m, "
        f"{plan.planning_seconds:.1f} s ({plan.planner}, seed {plan.seed}, {plan.status.value})"
    )
    return 0
