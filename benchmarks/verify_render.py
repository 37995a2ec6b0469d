"""Seconds to verify, render and export towers of generated boxes (and optionally a real set).

For each tower size: the nominal verification (full and convex definitions), one noisy trial
(full; a trial stops at the first failure, a standing tower runs to the end), the PNG (two
views), the GIF (one frame per object) and the glTF export, on centred stacks of
10 x 10 x 5 cm boxes that stand. With ``--objects DIR`` the objects of that set are also
stacked by dropping each on the previous one in a physics world and the settled result is
measured the same way (it may be a pile rather than a tower: the timing is what counts).

    python benchmarks/verify_render.py --sizes 2,5,10 [--objects DIR]

The machine may be shared: the load average before and after is printed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from stackplan.assets import ObjectSet, load_object_set, write_convex_set
from stackplan.export import export_tower
from stackplan.physics import Pose, World
from stackplan.physics.build import BuildParams, placement_errors
from stackplan.planfile import Placement, Plan, Status
from stackplan.render import RenderParams, render_build, render_plan
from stackplan.verify import verify_plan


def plan_of(object_set: ObjectSet, poses: list[Pose], height: float) -> Plan:
    placements = tuple(
        Placement(obj.id, pose, 0.0, 0.0, 0.0) for obj, pose in zip(object_set, poses, strict=False)
    )
    return Plan(
        placements=placements,
        planner="benchmark",
        parameters={},
        simulation={},
        seed=0,
        status=Status.ALL_PLACED,
        objects_root=str(object_set.root),
        manifest_sha256=object_set.manifest_sha256,
        object_hashes={o.id: o.sha256 for o in object_set},
        height_m=height,
        planning_seconds=0.0,
    )


def dropped_plan(object_set: ObjectSet) -> Plan:
    """Drop each object (largest face down) onto the previous ones and keep where all settle."""
    with World() as world:
        bodies = []
        for obj in object_set:
            top = max((world.aabb(b)[1, 2] for b in bodies), default=0.0)
            body = world.add(obj, definition="full", pose=Pose([0, 0, 1.0], [0, 0, 0, 1]))
            lowest = world.aabb(body)[0, 2]
            world.set_pose(body, Pose([0, 0, 1.0 - lowest + top + 0.001], [0, 0, 0, 1]))
            bodies.append(body)
            world.step(480)
        poses = [world.pose(b) for b in bodies]
        height = max(world.aabb(b)[1, 2] for b in bodies)
    return plan_of(object_set, poses, height)


def seconds(work) -> float:
    started = time.perf_counter()
    work()
    return time.perf_counter() - started


def measure(label: str, plan: Plan, objects: list) -> str:
    full = seconds(lambda: verify_plan(plan, objects, BuildParams()))
    convex = seconds(lambda: verify_plan(plan, objects, BuildParams(definition="convex")))
    noisy = BuildParams(noise_mm=2.0, noise_deg=1.0, trials=1)
    trial = seconds(lambda: verify_plan(plan, objects, noisy, rng=0)) - full
    png = seconds(lambda: render_plan(plan, objects, RenderParams()))
    gif = seconds(lambda: render_build(plan, objects, RenderParams()))
    with tempfile.TemporaryDirectory() as folder:
        glb = seconds(lambda: export_tower(plan, objects, Path(folder) / "t.glb"))
    return (
        f"{label:<28} {plan.count:>7} {full:>9.2f} {convex:>11.2f} {trial:>9.2f} "
        f"{png:>7.2f} {gif:>7.2f} {glb:>7.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="2,5,10", help="box tower sizes")
    parser.add_argument("--objects", type=Path, default=None, help="also an objects set")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    placement_errors(1, BuildParams(noise_mm=1.0), np.random.default_rng(0))  # warm imports
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(
        f"{'tower':<28} {'objects':>7} {'verify s':>9} {'convex s':>11} {'trial s':>9} "
        f"{'png s':>7} {'gif s':>7} {'glb s':>7}"
    )
    with tempfile.TemporaryDirectory() as folder:
        for size in sizes:
            boxes = {f"box{i:02d}": trimesh.creation.box([0.1, 0.1, 0.05]) for i in range(size)}
            object_set = load_object_set(write_convex_set(Path(folder) / f"boxes{size}", boxes))
            poses = [Pose([0, 0, 0.025 + 0.05 * i], [0, 0, 0, 1]) for i in range(size)]
            plan = plan_of(object_set, poses, 0.05 * size)
            print(measure(f"{size} boxes", plan, list(object_set)))
    if args.objects is not None:
        object_set = load_object_set(args.objects)
        plan = dropped_plan(object_set)
        objects = [object_set.get(i) for i in plan.object_ids]
        print(measure(f"{args.objects.name} (dropped)", plan, objects))
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
