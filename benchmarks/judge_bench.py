"""How often the judge fails a tower that stands: noisy builds of towers known to stand.

    python benchmarks/judge_bench.py [--objects DIR] [--stones DIR] [--stones-count 5]
        [--sizes 1 2 3] [--towers 5] [--trials 20] [--noise 2:1 2:2] [--moved-mm 3]
        [--margin-mm 5] [--tilt-deg 10] [--judge PATH] [--seed 0]

The towers are made, not planned, so that they stand by construction. A base object is put
on the ground at one of its resting poses (:func:`stackplan.planning.resting.resting_poses`,
most probable first) and left to settle in a :class:`~stackplan.physics.build.TowerBuild`; its
settled pose is its target. A taller tower puts the next object (lighter than the base), at
its most probable resting pose, centred over the previous object's centre of mass just above
the top of the settled tower's bounding box, lets it settle, and takes the settled poses as
the targets. A tower is kept when its nominal build (from those targets) stands with every
object moved less than ``--moved-mm`` and every object's base is well supported: the centre
of mass of it and of everything above it lies at least ``--margin-mm`` inside the polygon of
its contact points with what lies below it (the ground, or the previous object), so that it
takes a tilt of at least ``--tilt-deg`` to carry it over the polygon's edge. Up to
``--towers`` towers of each size are kept, the heaviest bases first.

Each kept tower is then verified with placement noise (``verify_plan``, ``--trials`` builds
per noise level, seeded). Every noisy build the judge fails is counted in the false-failure
rate: the placement error is a few millimetres and degrees, small against the support margins,
so a failure is suspect. The failures by kind and the median displacement and rotation of the
failed builds tell the judge's false failures (a stone that went nowhere: about a millimetre,
"moving") from real falls in the simulation (tens of millimetres, "fell" or "tipped").

``--objects`` defaults to the demo set (:func:`stackplan.preprocess.demo_objects`);
``--stones`` adds a second set (default ``/work/data/stones92`` when it exists), of which the
first ``--stones-count`` objects are used. ``--judge`` verifies with another copy of
``stackplan/verify.py`` (an older one, say), loaded from that file; the towers are made and
filtered with the installed one either way, so both judges see the same towers.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from stackplan.assets import ObjectSet, load_object_set
from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.build import BuildParams, TowerBuild
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planfile import Placement, Plan, Status
from stackplan.planning.polygons import convex_hull_2d, signed_margin
from stackplan.planning.resting import resting_poses

STONES = Path("/work/data/stones92")
DROP_GAP_M = 0.001  # the next object is released this far above the tower's bounding box


@dataclass(frozen=True)
class Tower:
    """A tower that stands: its objects bottom up and their settled (target) poses."""

    objects: tuple[ObjectDef, ...]
    poses: tuple[Pose, ...]
    margin_mm: float  # the smallest support margin of its objects
    tilt_deg: float  # the smallest tilt that takes one of them over its support's edge
    top_m: float  # the top of its bounding box


def load_judge(path: Path | None) -> ModuleType:
    """The verify module to judge with: the installed one, or a copy loaded from ``path``."""
    if path is None:
        import stackplan.verify

        return stackplan.verify
    spec = importlib.util.spec_from_file_location("judge_under_test", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"judge_bench: error: cannot load a module from {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being made
    spec.loader.exec_module(module)
    return module


def placements_of(objects: Sequence[ObjectDef], poses: Sequence[Pose]) -> list[Placement]:
    return [Placement(o.id, p, 0.0, 0.0, 0.0) for o, p in zip(objects, poses, strict=True)]


def settle(objects: Sequence[ObjectDef], poses: Sequence[Pose], simulation: SimParams):
    """Build the tower nominally with verify's times: its result, each object's support
    (margin mm, tipping tilt deg) as an (n, 2) array, and the top of its bounding box."""
    with TowerBuild(BuildParams(), simulation) as build:
        for placement, obj in zip(placements_of(objects, poses), objects, strict=True):
            build.place(placement, obj)
        build.hold()
        result = build.result()
        world, bodies = build.world, build.bodies
        margins = []
        for i, body in enumerate(bodies):
            below = world.ground_uid if i == 0 else bodies[i - 1]
            points = world.contacts(body, below).position_on_b
            if len(points) == 0:
                margins.append((-np.inf, -90.0))
                continue
            above = bodies[i:]
            masses = np.array([b.obj.mass_kg for b in above])
            centres = np.array([world.pose(b).position for b in above])
            com = (masses[:, None] * centres).sum(axis=0) / masses.sum()
            margin = signed_margin(com[:2], convex_hull_2d(points[:, :2]))
            # the smallest tilt that takes the centre of mass over the polygon's edge
            lever = com[2] - float(points[:, 2].mean())
            margins.append((margin, np.degrees(np.arctan2(margin, lever))))
        top = max(float(world.aabb(b)[1, 2]) for b in bodies)
    return result, np.array(margins).reshape(-1, 2) * [1000.0, 1.0], top


def make_towers(
    objects: Sequence[ObjectDef],
    sizes: Sequence[int],
    *,
    per_size: int,
    moved_mm: float,
    margin_mm: float,
    tilt_deg: float,
    simulation: SimParams,
) -> dict[int, list[Tower]]:
    """Up to ``per_size`` standing towers of each size, the heaviest bases first; a tower of
    n + 1 objects is one of n objects with another, lighter than its base, on top."""
    objects = sorted(objects, key=lambda o: -o.mass_kg)  # heavy ones below
    rests = {o.id: resting_poses(o.load_mesh(), name=o.id) for o in objects}

    def kept(stack: list[ObjectDef], poses: list[Pose]) -> Tower | None:
        result, margins, top = settle(stack, poses, simulation)
        if not result.stands(len(stack)):
            return None
        if max(m.displacement_mm for m in result.motions) >= moved_mm:
            return None
        margin, tilt = margins.min(axis=0)
        if margin < margin_mm or tilt < tilt_deg:
            return None
        return Tower(tuple(stack), tuple(poses), float(margin), float(tilt), top)

    def grown(tower: Tower, obj: ObjectDef) -> Tower | None:
        rest = rests[obj.id][0]
        centre = tower.poses[-1].position
        drop = Pose.from_rotation(
            [centre[0], centre[1], tower.top_m + DROP_GAP_M + rest.com_height_m], rest.rotation
        )
        stack = [*tower.objects, obj]
        result, _, _ = settle(stack, [*tower.poses, drop], simulation)
        if any(m.displacement_mm >= moved_mm for m in result.motions[:-1]):
            return None
        return kept(stack, list(result.poses))

    level: list[Tower] = []
    for base in objects:
        if len(level) >= per_size:
            break
        for rest in rests[base.id]:
            start = Pose.from_rotation([0.0, 0.0, rest.com_height_m], rest.rotation)
            result, _, _ = settle([base], [start], simulation)
            tower = kept([base], list(result.poses))
            if tower is not None:
                level.append(tower)
                break
    towers = {1: level}
    for size in range(2, max(sizes) + 1):
        level = []
        for tower in towers[size - 1]:
            base = objects.index(tower.objects[0])
            for obj in objects[base + 1 :]:  # lighter than the base
                if len(level) >= per_size:
                    break
                if obj in tower.objects:
                    continue
                taller = grown(tower, obj)
                if taller is not None:
                    level.append(taller)
        towers[size] = level
    return {n: towers[n] for n in sizes}


def plan_of(tower: Tower, object_set: ObjectSet) -> Plan:
    return Plan(
        placements=tuple(placements_of(tower.objects, tower.poses)),
        planner="judge_bench",
        parameters={},
        simulation={},
        seed=0,
        status=Status.ALL_PLACED,
        objects_root=str(object_set.root),
        manifest_sha256=object_set.manifest_sha256,
        object_hashes={o.id: o.sha256 for o in tower.objects},
        height_m=tower.top_m,
        planning_seconds=0.0,
    )


def parse_noise(text: str) -> tuple[float, float]:
    mm, _, deg = text.partition(":")
    try:
        return float(mm), float(deg)
    except ValueError:
        raise argparse.ArgumentTypeError(f"noise {text!r} is not MM:DEG") from None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=Path, default=None, help="objects set (default: demo)")
    parser.add_argument("--stones", type=Path, default=None, help=f"second set (default {STONES})")
    parser.add_argument("--stones-count", type=int, default=5, help="objects of the second set")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 3], help="tower sizes")
    parser.add_argument("--towers", type=int, default=5, help="towers per size and set")
    parser.add_argument("--trials", type=int, default=20, help="noisy builds per tower")
    parser.add_argument(
        "--noise", type=parse_noise, nargs="+", default=[(2.0, 1.0), (2.0, 2.0)], help="MM:DEG"
    )
    parser.add_argument("--moved-mm", type=float, default=3.0, help="a kept tower moves less")
    parser.add_argument("--margin-mm", type=float, default=5.0, help="smallest support margin")
    parser.add_argument("--tilt-deg", type=float, default=10.0, help="smallest tipping tilt")
    parser.add_argument("--judge", type=Path, default=None, help="verify.py to judge with")
    parser.add_argument("--seed", type=int, default=0, help="seed of the placement errors")
    args = parser.parse_args()
    judge = load_judge(args.judge)
    simulation = SimParams()
    if args.objects is None:
        from stackplan.preprocess import demo_objects

        first = load_object_set(demo_objects())
        sets = [("demo", first, first.objects)]
    else:
        first = load_object_set(args.objects)
        sets = [(args.objects.name, first, first.objects)]
    stones = args.stones or (STONES if (STONES / "objects.json").is_file() else None)
    if stones is not None:
        full = load_object_set(stones)
        sets.append((stones.name, full, full.objects[: args.stones_count]))
    print(f"judge: {args.judge or judge.__file__}")
    print(
        "| objects | stones | noise | towers | trials | false-failure rate "
        "| failures by kind | failed: median mm, deg |"
    )
    print("|---|---|---|---|---|---|---|---|")
    began = time.perf_counter()
    listing = []
    for name, object_set, objects in sets:
        towers = make_towers(
            objects,
            args.sizes,
            per_size=args.towers,
            moved_mm=args.moved_mm,
            margin_mm=args.margin_mm,
            tilt_deg=args.tilt_deg,
            simulation=simulation,
        )
        for size in args.sizes:
            listing += [
                f"{name} {size}: {'/'.join(o.id for o in t.objects)} "
                f"({t.margin_mm:.0f} mm, {t.tilt_deg:.0f} deg)"
                for t in towers[size]
            ]
            for noise_mm, noise_deg in args.noise:
                params = judge.BuildParams(
                    noise_mm=noise_mm, noise_deg=noise_deg, trials=args.trials
                )
                failed = []
                for tower in towers[size]:
                    report = judge.verify_plan(
                        plan_of(tower, object_set), list(tower.objects), params, rng=args.seed
                    )
                    failed += [t for t in report.trials if not t.stands]
                trials = len(towers[size]) * args.trials
                kinds = Counter(t.failure for t in failed)
                by_kind = ", ".join(f"{k} {v}" for k, v in kinds.most_common()) or "-"
                motion = (
                    f"{np.median([t.max_displacement_mm for t in failed]):.1f}, "
                    f"{np.median([t.max_rotation_deg for t in failed]):.1f}"
                    if failed
                    else "-"
                )
                rate = f"{len(failed) / trials:.3f}" if trials else "-"
                print(
                    f"| {name} | {size} | {noise_mm:g} mm, {noise_deg:g} deg "
                    f"| {len(towers[size])} | {trials} | {rate} | {by_kind} | {motion} |",
                    flush=True,
                )
    print(f"\n{time.perf_counter() - began:.0f} s; towers (smallest support margin, tipping tilt):")
    for line in listing:
        print(f"  {line}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
