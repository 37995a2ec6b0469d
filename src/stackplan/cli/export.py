"""``stackplan export PLAN --out tower.glb``: the tower as a glTF scene for any 3D viewer."""

from __future__ import annotations

import argparse
from pathlib import Path

from stackplan.cli.common import add_command
from stackplan.errors import ParameterError
from stackplan.export import export_tower
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.text import plural


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "export",
        help="write a planned tower as a glTF (.glb) scene",
        description=(
            "Write the plan's tower as binary glTF: one node per object (named by its id) with "
            "its full mesh and planned pose, in metres. glTF viewers expect y up, so the scene "
            "is turned z-up -> y-up unless --up z."
        ),
    )
    parser.add_argument("plan", type=Path, help="plan file (stackplan plan --out)")
    parser.add_argument("--out", type=Path, required=True, help="the .glb file to write")
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set folder (default: the plan's)"
    )
    parser.add_argument(
        "--up", choices=("y", "z"), default="y", help="up axis of the scene (default: y)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    plan = load_plan(args.plan)
    _, objects = load_plan_objects(plan, args.objects, source=str(args.plan))
    if args.out.suffix.lower() != ".glb":
        raise ParameterError(f"--out {args.out}: the file name must end in .glb")
    export_tower(plan, objects, args.out, up=args.up)
    print(f"wrote {args.out} ({plural(plan.count, 'object')}, {args.up} up)")
    return 0
