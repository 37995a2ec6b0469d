"""``stackplan rocks OUT``: write a synthetic scan of rocks (a mesh, or bare points)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from stackplan.cli.common import add_command, add_dataclass_arguments, dataclass_from_args
from stackplan.errors import ParameterError
from stackplan.fileio import atomic_write_bytes
from stackplan.geometry.rocks import RockParams, SceneParams, scene_file_bytes
from stackplan.text import plural

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "rocks",
        help="write a synthetic scan of rocks",
        description=(
            "Write one scene file that looks like a scan: COUNT irregular, non-convex rocks "
            "(slabs, boulders, elongated and angular stones) lying apart, optionally on a "
            "ground plane, as a mesh or (--points N) as bare points with sensor-like noise. "
            "OUT ends in .obj or .ply."
        ),
    )
    parser.add_argument("out", type=Path, help="scene file to write (.obj or .ply)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    scene = parser.add_argument_group("scene")
    add_dataclass_arguments(scene, SceneParams)
    rock = parser.add_argument_group("rock shape")
    add_dataclass_arguments(rock, RockParams)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = dataclass_from_args(SceneParams, args)
    rock_params = dataclass_from_args(RockParams, args)
    out: Path = args.out
    suffix = out.suffix.lower()
    if suffix not in (".obj", ".ply"):
        raise ParameterError(f"{out}: the scene file must end in .obj or .ply")
    if out.exists() and not args.overwrite:
        raise ParameterError(f"{out}: exists; pass --overwrite to replace it")
    data = scene_file_bytes(params, seed=args.seed, suffix=suffix, rock_params=rock_params)
    atomic_write_bytes(out, data)
    what = plural(params.points, "point") if params.points else "a mesh"
    ground = " on a ground plane" if params.ground else ""
    print(f"wrote {out}: {plural(params.count, 'rock')}{ground} as {what} (seed {args.seed})")
    return 0
