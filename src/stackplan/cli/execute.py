"""``stackplan execute PLAN --trials N --noise-mm MM --noise-deg DEG [--loop open|closed]``:
a simulated robot builds the plan with placement errors, open loop or re-planning after each
placement, and the command reports how much of the tower stands.

Exit status 0 when the trials ran (whatever stood), 2 for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stackplan.cli.common import LazyBar, add_dataclass_arguments, dataclass_from_args
from stackplan.cli.plan import parse_param
from stackplan.errors import ParameterError
from stackplan.execute import ExecuteParams, ExecuteReport, execute_plan, render_trial
from stackplan.fileio import atomic_write_json, dumps_json
from stackplan.planfile import load_plan, load_plan_object_set
from stackplan.render import RenderParams, write_gif
from stackplan.text import plural


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "execute",
        help="simulate a robot building the plan with placement errors, open or closed loop",
        description=(
            "Build the plan --trials times as a robot with placement errors would (the error "
            "model of verify --noise-mm/--noise-deg; every object dynamic and left to settle). "
            "Open loop: every target as planned. Closed loop: after each placement the settled "
            "poses are observed (with --observe-noise-mm/--observe-noise-deg) and the rest of "
            "the plan's objects is re-planned on the tower as observed (stackplan replan's "
            "machinery, the contact planner with the plan's parameters and the --param given). "
            "Reports the count standing at the end, the standing rate of the planned count and "
            "the re-planning time; --gif animates trial 0."
        ),
    )
    parser.add_argument("plan", type=Path, help="plan file (stackplan plan --out)")
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set folder (default: the plan's)"
    )
    add_dataclass_arguments(parser.add_argument_group("execution"), ExecuteParams)
    parser.add_argument("--seed", type=int, default=0, help="seed of the trials (default: 0)")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="closed loop: a contact parameter of the re-plans (VALUE as JSON); repeatable",
    )
    parser.add_argument("--gif", type=Path, default=None, help="animated GIF of trial 0")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    parser.set_defaults(func=run)


def report_lines(report: ExecuteReport, *, source: str) -> list[str]:
    """The human-readable report: one row per trial, then the summary."""
    p = report.params
    observe = (
        f" (re-plan {p.replan}), observation noise {p.observe_noise_mm:g} mm / "
        f"{p.observe_noise_deg:g} deg"
        if p.loop == "closed"
        else ""
    )
    lines = [
        f"execute {source}: {plural(report.planned, 'object')} planned, {p.loop} loop, "
        f"placement noise {p.noise_mm:g} mm / {p.noise_deg:g} deg{observe}, "
        f"judged from the {p.judge} pose, "
        f"{plural(len(report.trials), 'trial')} (seed {report.seed})",
        f"  {'#':>3}  {'placed':>6} {'standing':>8} {'replans':>7} {'replan s':>8}  result",
    ]
    for t in report.trials:
        result = "stands" if t.stands else f"{t.failed_object or '-'} {t.failure or 'not placed'}"
        lines.append(
            f"  {t.index:>3}  {t.placed:>6} {t.standing:>8} {len(t.replans):>7} "
            f"{t.replan_seconds:>8.1f}  {result}"
        )
    lines.append(
        f"mean standing {report.mean_standing:.2f} of {report.planned}, standing rate "
        f"{report.standing_rate:.2f}, at the planned count or one lower "
        f"{report.near_rate:.2f}, re-planning {report.replan_seconds:.1f} s a trial"
    )
    return lines


def run(args: argparse.Namespace) -> int:
    params = dataclass_from_args(ExecuteParams, args)
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    overrides = dict(parse_param(text) for text in args.param)
    plan = load_plan(args.plan)
    object_set = load_plan_object_set(plan, args.objects, source=str(args.plan))
    # the bar opens at the first trial, once the plan is checked: errors print alone
    with LazyBar(unit="trial", desc="execute") as bar:
        report = execute_plan(
            plan,
            object_set,
            params,
            seed=args.seed,
            replan_overrides=overrides,
            progress=bar.show,
            source=str(args.plan),
        )
    data = report.to_dict()
    data["plan"]["path"] = str(args.plan)
    if args.gif is not None:
        render = RenderParams()
        title = f"{params.loop} loop, {params.noise_mm:g} mm / {params.noise_deg:g} deg · "
        frames = render_trial(report.trials[0], object_set, render, title=title)
        write_gif(args.gif, frames, render, metadata={"execute": data["parameters"]})
        data["gif"] = str(args.gif)
    if args.out is not None:
        atomic_write_json(args.out, data)
    if args.json:
        sys.stdout.write(dumps_json(data))
    else:
        print("\n".join(report_lines(report, source=str(args.plan))))
        for path in (args.gif, args.out):
            if path is not None:
                print(f"wrote {path}")
    return 0
