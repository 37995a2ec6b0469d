"""``stackplan verify PLAN``: build the tower in physics as a robot would and say if it stands.

Exit status: 0 when the check ran, whether or not the tower stands (the output says which);
2 for bad input. With ``--check`` a tower that does not stand exits 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stackplan.cli.common import (
    LazyBar,
    add_command,
    add_dataclass_arguments,
    add_mujoco_argument,
    dataclass_from_args,
    mujoco_parameters,
)
from stackplan.errors import ParameterError
from stackplan.fileio import atomic_write_json, dumps_json
from stackplan.physics.build import BuildParams
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.text import plural
from stackplan.verify import ENGINES, VerifyReport, verify_plan


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "verify",
        help="check in physics that a planned tower stands",
        description=(
            "Build the plan's tower with every object dynamic (nothing frozen), placing the "
            "objects one at a time in plan order at their target poses and letting each "
            "settle, then simulate a few more seconds. Report per object how far it ended "
            "from its target pose (drop, rise, slide, rotation) and whether the tower stands. "
            "With --noise-mm/--noise-deg the build is repeated --trials times with random "
            "placement errors and the standing rate is reported. Exit 0 whether or not the "
            "tower stands (2 on bad input; with --check, 1 when it does not stand)."
        ),
    )
    parser.add_argument("plan", type=Path, help="plan file (stackplan plan --out)")
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set folder (default: the plan's)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the placement errors")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    parser.add_argument("--check", action="store_true", help="exit 1 when the tower does not stand")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="pybullet",
        help="physics engine that builds the tower (mujoco: pip install 'stackplan[mujoco]')",
    )
    add_dataclass_arguments(parser.add_argument_group("verification"), BuildParams)
    add_mujoco_argument(parser, "with --engine mujoco")
    parser.set_defaults(func=run)


def report_lines(report: VerifyReport, *, source: str) -> list[str]:
    """The human-readable report: one row per object, then the verdict."""
    p = report.params
    lines = [
        f"verify {source} in {report.engine}: {plural(report.count, 'object')}, "
        f"{p.definition} definition, "
        f"settle {p.settle_s:g} s after each, hold {p.hold_s:g} s; "
        f"limits {p.displacement_mm:g} mm, {p.rotation_deg:g} deg, {p.speed_mm_s:g} mm/s",
        f"  {'#':>2}  {'object':<16} {'off mm':>7} {'drop mm':>8} {'rise mm':>8} "
        f"{'slide mm':>9} {'turn deg':>9} {'speed mm/s':>10} {'shift mm':>9}  result",
    ]
    for m in report.objects:
        lines.append(
            f"  {m.index:>2}  {m.object_id:<16} {m.displacement_mm:>7.2f} {m.drop_mm:>8.2f} "
            f"{m.rise_mm:>8.2f} {m.slide_mm:>9.2f} {m.rotation_deg:>9.2f} "
            f"{m.final_speed_mm_s:>10.2f} {m.release_shift_mm:>9.2f}  {m.failure or 'ok'}"
        )
    if report.stands:
        lines.append(f"the tower stands (height {report.height_m:.3f} m)")
    else:
        failed = ", ".join(f"{m.object_id} {m.failure}" for m in report.failures)
        lines.append(f"the tower does NOT stand: {failed}")
    if report.standing_rate is not None:
        standing = sum(t.stands for t in report.trials)
        lines.append(
            f"with placement noise {p.noise_mm:g} mm, {p.noise_deg:g} deg: standing rate "
            f"{report.standing_rate:.2f} ({standing} of {plural(len(report.trials), 'trial')}, "
            f"seed {report.seed})"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    params = dataclass_from_args(BuildParams, args)
    mujoco_params = mujoco_parameters(args)
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    plan = load_plan(args.plan)
    _, objects = load_plan_objects(plan, args.objects, source=str(args.plan))
    # the bar opens at the first build, once verify_plan has checked the plan: errors print alone
    with LazyBar(unit="build", desc="verify") as bar:
        report = verify_plan(
            plan,
            objects,
            params,
            rng=args.seed,
            progress=bar.show,
            source=str(args.plan),
            engine=args.engine,
            mujoco_params=mujoco_params,
        )
    data = report.to_dict()
    data["plan"]["path"] = str(args.plan)
    if args.out is not None:
        atomic_write_json(args.out, data)
    if args.json:
        sys.stdout.write(dumps_json(data))
    else:
        print("\n".join(report_lines(report, source=str(args.plan))))
        if args.out is not None:
            print(f"wrote {args.out}")
    return 1 if args.check and not report.stands else 0
