"""``stackplan demo [--out DIR]``: the whole job on the built-in demo stones.

Preprocess the shipped real stones (cached), plan a tower with the default planner, verify it in
physics, render it and export it, then print a summary table. Everything the demo writes
appears in ``DIR`` at once when it finishes (a failed or interrupted run leaves ``DIR`` as it
was). ``DIR`` is replaced only if it is empty or a previous demo's output.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from stackplan import __version__
from stackplan.assets import load_object_set
from stackplan.cli.common import LazyBar, add_command, add_dataclass_arguments, dataclass_from_args
from stackplan.cli.plan import outcome_lines
from stackplan.errors import InputFileError, ParameterError
from stackplan.export import export_tower
from stackplan.fileio import atomic_directory, atomic_write_json, atomic_write_text
from stackplan.physics.build import BuildParams
from stackplan.planfile import save_plan
from stackplan.planning.api import run_planner
from stackplan.planning.progress import TqdmProgress
from stackplan.planning.registry import DEFAULT_PLANNER
from stackplan.preprocess import PreprocessEvent, demo_objects
from stackplan.render import (
    RenderParams,
    plan_metadata,
    render_build,
    render_plan,
    write_gif,
    write_png,
)
from stackplan.text import plural
from stackplan.verify import verify_plan

DEFAULT_OUT = Path("stackplan-demo")
#: The demo verifies as the benchmark does: nominally, then 10 builds with 2 mm / 2 degree
#: placement errors (a robot's), so its summary says how robust the tower is.
VERIFY_DEFAULTS = {"noise_mm": 2.0, "noise_deg": 2.0, "trials": 10}
#: The file that marks a folder as a demo's output (so a rerun may replace it).
MARKER = "demo.json"

T = TypeVar("T")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "demo",
        help="run the whole job on the built-in demo stones",
        description=(
            "Preprocess the 10 real scanned stones shipped with stackplan (cached after the "
            f"first run), plan a tower with the default planner ({DEFAULT_PLANNER}), verify it "
            "in physics, render it (PNG and build GIF), export it (glTF) and print a summary. "
            "The outputs appear in --out when everything is done."
        ),
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: ./{DEFAULT_OUT})"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the plan (default: 0)")
    parser.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="preprocessing cache (default: $STACKPLAN_CACHE or ~/.cache/stackplan)",
    )
    parser.add_argument(
        "--no-gif", dest="gif", action="store_false", help="skip the build animation"
    )
    add_dataclass_arguments(
        parser.add_argument_group("verification (--noise-mm 0 --noise-deg 0: nominal only)"),
        BuildParams,
        defaults=VERIFY_DEFAULTS,
    )
    parser.set_defaults(func=run)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputFileError(f"{out}: exists and is not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise InputFileError(
            f"{out}: exists and is not a stackplan demo folder (no {MARKER}); choose another --out"
        )


class _Stages:
    """Times each stage and remembers what it wrote."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, float, str]] = []

    @contextmanager
    def stage(self, name: str, output: str = ""):
        started = time.perf_counter()
        row: dict[str, str] = {"output": output}
        yield row
        self.rows.append((name, time.perf_counter() - started, row["output"]))

    def timed(self, name: str, output: str, work: Callable[[], T]) -> T:
        with self.stage(name, output):
            return work()


def summary_lines(data: dict[str, Any], stages: list[tuple[str, float, str]]) -> list[str]:
    """The summary table printed at the end of the demo."""
    tower = data["tower"]
    objects = ", ".join(tower["objects"]) or "none"
    lines = [
        "",
        f"stackplan demo: {plural(data['objects_considered'], 'demo stone')}, "
        f"planner {data['planner']}, seed {data['seed']}",
        f"  objects in the tower : {tower['count']} ({objects})",
        *(f"  {'search' if i == 0 else '':<21}: {line}" for i, line in enumerate(tower["search"])),
        f"  height               : {tower['height_m']:.3f} m",
        f"  stands               : {'yes' if data['verify']['stands'] else 'NO'}"
        + (
            f" (failed: {', '.join(data['verify']['failures'])})"
            if data["verify"]["failures"]
            else ""
        ),
    ]
    if data["verify"]["standing_rate"] is not None:
        params = data["verify"]["parameters"]
        lines.append(
            f"  standing rate        : {data['verify']['standing_rate']:.2f} with placement "
            f"noise {params['noise_mm']:g} mm, {params['noise_deg']:g} deg "
            f"({plural(params['trials'], 'trial')})"
        )
    lines += [
        "",
        f"  {'stage':<11} {'seconds':>8}  output",
    ]
    for name, seconds, output in stages:
        lines.append(f"  {name:<11} {seconds:>8.1f}  {output}")
    lines.append(f"  {'total':<11} {sum(s for _, s, _ in stages):>8.1f}")
    return lines


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    verify_params = dataclass_from_args(BuildParams, args, defaults=VERIFY_DEFAULTS)
    render_params = RenderParams()
    out: Path = args.out
    _check_out(out)
    stages = _Stages()

    with stages.stage("preprocess") as row:
        with LazyBar(unit="object", desc="preprocess") as bar:

            def preprocess_progress(event: PreprocessEvent) -> None:
                if event.stage == "objects" and event.total:
                    bar.show(event.done, event.total)

            objects_root = demo_objects(args.cache, progress=preprocess_progress)
        object_set = load_object_set(objects_root)
        row["output"] = str(objects_root)

    with atomic_directory(out) as tmp:
        with stages.stage("plan", str(out / "plan.json")), TqdmProgress() as progress:
            plan = run_planner(
                object_set, planner=DEFAULT_PLANNER, seed=args.seed, progress=progress
            )
            save_plan(plan, tmp / "plan.json")
        objects = [object_set.get(i) for i in plan.object_ids]

        with (
            stages.stage("verify", str(out / "verify.json")),
            LazyBar(unit="build", desc="verify") as bar,
        ):
            report = verify_plan(plan, objects, verify_params, rng=args.seed, progress=bar.show)
            verify_data = report.to_dict()
            verify_data["plan"]["path"] = str(out / "plan.json")
            atomic_write_json(tmp / "verify.json", verify_data)

        metadata = {**plan_metadata(plan, render_params), "plan": str(out / "plan.json")}
        pictures = [str(out / "tower.png")] + ([str(out / "build.gif")] if args.gif else [])
        with stages.stage("render", ", ".join(pictures)):
            write_png(
                tmp / "tower.png", render_plan(plan, objects, render_params), metadata=metadata
            )
            if args.gif:
                frames = render_build(plan, objects, render_params)
                write_gif(tmp / "build.gif", frames, render_params, metadata=metadata)

        stages.timed(
            "export", str(out / "tower.glb"), lambda: export_tower(plan, objects, tmp / "tower.glb")
        )

        data = {
            "format": "stackplan.demo",
            "version": 1,
            "stackplan_version": __version__,
            "seed": args.seed,
            "planner": plan.planner,
            "objects_root": str(objects_root),
            "objects_considered": len(object_set),
            "tower": {
                "count": plan.count,
                "height_m": plan.height_m,
                "objects": list(plan.object_ids),
                "search": outcome_lines(plan),
            },
            "verify": {
                "stands": report.stands,
                "standing_rate": report.standing_rate,
                "failures": [f"{m.object_id} {m.failure}" for m in report.failures],
                "parameters": dataclasses.asdict(verify_params),
            },
            "render": dataclasses.asdict(render_params),
            "outputs": {
                "plan": str(out / "plan.json"),
                "verify": str(out / "verify.json"),
                "png": str(out / "tower.png"),
                "gif": str(out / "build.gif") if args.gif else None,
                "glb": str(out / "tower.glb"),
                "summary": str(out / "summary.txt"),
            },
        }
        lines = summary_lines(data, stages.rows)
        data["stages"] = [{"stage": n, "seconds": s, "output": o} for n, s, o in stages.rows]
        atomic_write_json(tmp / MARKER, data)
        atomic_write_text(tmp / "summary.txt", "\n".join(lines).lstrip("\n") + "\n")
    print("\n".join(lines))
    return 0
