"""``stackplan render PLAN --out tower.png [--gif build.gif]``: pictures of a planned tower."""

from __future__ import annotations

import argparse
from pathlib import Path

from stackplan.cli.common import add_command, add_dataclass_arguments, dataclass_from_args
from stackplan.errors import ParameterError
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.render import (
    RenderParams,
    plan_metadata,
    render_build,
    render_plan,
    write_gif,
    write_png,
)
from stackplan.text import plural


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "render",
        help="render a planned tower to a PNG (several views) and a GIF of the build",
        description=(
            "Render the plan's tower headless with pybullet's tiny renderer at its planned "
            "poses: --out writes the views side by side as a PNG, --gif animates the build "
            "object by object (one frame per object). The floor grid has 10 cm squares."
        ),
    )
    parser.add_argument("plan", type=Path, help="plan file (stackplan plan --out)")
    parser.add_argument("--out", type=Path, default=None, help="PNG to write")
    parser.add_argument("--gif", type=Path, default=None, help="animated GIF of the build")
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set folder (default: the plan's)"
    )
    add_dataclass_arguments(parser.add_argument_group("pictures"), RenderParams)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.out is None and args.gif is None:
        raise ParameterError("nothing to write: give --out tower.png and/or --gif build.gif")
    params = dataclass_from_args(RenderParams, args)
    plan = load_plan(args.plan)
    _, objects = load_plan_objects(plan, args.objects, source=str(args.plan))
    metadata = {**plan_metadata(plan, params), "plan": str(args.plan)}
    if args.out is not None:
        write_png(args.out, render_plan(plan, objects, params), metadata=metadata)
        views = plural(params.views, "view")
        print(f"wrote {args.out} ({views} of {plural(plan.count, 'object')})")
    if args.gif is not None:
        frames = render_build(plan, objects, params)
        write_gif(args.gif, frames, params, metadata=metadata)
        print(f"wrote {args.gif} ({plural(len(frames), 'frame')})")
    return 0
