"""``stackplan export PLAN --out PATH``: the tower for viewers, simulators and robots.

The suffix of ``--out`` picks the format: ``.glb`` (glTF scene), ``.xml`` (MJCF scene for
MuJoCo), ``.sdf`` (SDF world, with a URDF per object), ``.json`` (pick-and-place sequence);
a path without a suffix is a folder that gets all four.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stackplan.cli.common import (
    add_command,
    add_mujoco_argument,
    mujoco_parameters,
)
from stackplan.errors import ParameterError
from stackplan.export.bundle import FOLDER_FILES, SUFFIXES, export_folder, write_format
from stackplan.export.pickplace import parse_base_frame
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.text import plural
from stackplan.verify import simulation_from_plan


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "export",
        help="write a planned tower as glTF, MJCF, SDF/URDF or a pick-and-place sequence",
        description=(
            "Write the plan's tower in metres. The suffix of --out picks the format: .glb "
            "(glTF scene, one node per object with its full mesh and pose; y up unless --up z), "
            ".xml (MJCF scene for MuJoCo: convex parts, masses, inertias, friction, ground, "
            "free bodies at their targets), .sdf (SDF world and one URDF per object), .json "
            "(pick-and-place sequence in the robot base frame --base-frame: pre-place, place, "
            "release per object; quaternions x, y, z, w). A path without a suffix is a folder "
            "that gets all of them (tower.glb, scene.xml, world.sdf, urdf/, pickplace.json, "
            "meshes/). MJCF and SDF files get their meshes/ folder beside them."
        ),
    )
    parser.add_argument("plan", type=Path, help="plan file (stackplan plan --out)")
    parser.add_argument(
        "--out", type=Path, required=True, help="a .glb, .xml, .sdf or .json file, or a folder"
    )
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set folder (default: the plan's)"
    )
    parser.add_argument(
        "--up", choices=("y", "z"), default="y", help="up axis of the glTF scene (default: y)"
    )
    parser.add_argument(
        "--definition",
        choices=("full", "convex"),
        default="full",
        help="which convex parts the MJCF and SDF collide with (default: full, verify's)",
    )
    parser.add_argument(
        "--base-frame",
        default="0,0,0,0,0,0,1",
        help="pose of the robot base in the world: x,y,z[,qx,qy,qz,qw] (metres, quaternion "
        "scalar last; default: the world frame)",
    )
    parser.add_argument(
        "--clearance-mm",
        type=float,
        default=50.0,
        help="height of the pre-place pose above the place pose, mm (default: 50)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing folder")
    add_mujoco_argument(parser, "the .xml scene")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    if args.clearance_mm < 0:
        raise ParameterError(f"--clearance-mm must be >= 0, got {args.clearance_mm}")
    base = parse_base_frame(args.base_frame)
    mujoco_params = mujoco_parameters(args)
    plan = load_plan(args.plan)
    _, objects = load_plan_objects(plan, args.objects, source=str(args.plan))
    suffix = out.suffix.lower()
    if suffix and suffix not in SUFFIXES:
        raise ParameterError(
            f"--out {out}: the suffix must be .glb, .xml, .sdf or .json (or none: a folder)"
        )
    options = dict(
        simulation=simulation_from_plan(plan, source=str(args.plan)),
        up=args.up,
        definition=args.definition,
        base_in_world=base,
        clearance_m=args.clearance_mm / 1000.0,
        mujoco_params=mujoco_params,
    )
    if suffix:
        write_format(SUFFIXES[suffix], out, plan, objects, **options)
        print(f"wrote {out} ({plural(plan.count, 'object')}, {SUFFIXES[suffix]})")
        return 0
    if out.exists() and not args.overwrite:
        raise ParameterError(f"{out}: exists; pass --overwrite to replace it")
    export_folder(plan, objects, out, **options)
    files = ", ".join(FOLDER_FILES.values())
    print(f"wrote {out}/ ({plural(plan.count, 'object')}: {files}, meshes/)")
    return 0
