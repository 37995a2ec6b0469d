"""What each object of a set offers the next stone: per resting pose, its probability, the radius
of the largest circle inside its base and inside its top patch, and the top's tilt.

    python benchmarks/top_census.py OBJECTS_DIR [--poses 6]

A stone can only go where the one below offers a place; this census is the evidence behind
"what is left is tops" in docs/planners.md.
"""

from __future__ import annotations

import argparse

import numpy as np

from stackplan.assets import load_object_set
from stackplan.errors import StackplanError
from stackplan.planning.resting import RestingParams, resting_poses


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("objects", help="objects folder")
    parser.add_argument("--poses", type=int, default=6, help="most probable poses per object")
    args = parser.parse_args()
    try:
        object_set = load_object_set(args.objects)
    except StackplanError as exc:
        parser.exit(2, f"top_census: error: {exc}\n")
    print(
        "| object | mass kg | best top radius cm "
        "| poses: probability, base r cm, top r cm, tilt deg |"
    )
    print("|---|---|---|---|")
    for obj in object_set:
        poses = resting_poses(obj.load_mesh(), params=RestingParams(), name=obj.id)[: args.poses]
        cells, best = [], 0.0
        for pose in poses:
            base, top = pose.base.inner_radius_m, pose.top.inner_radius_m
            best = max(best, top)
            tilt = np.degrees(pose.top.tilt_rad)
            cells.append(f"{pose.probability:.2f}, {100 * base:.1f}, {100 * top:.1f}, {tilt:.0f}")
        print(f"| {obj.id} | {obj.mass_kg:.2f} | {100 * best:.1f} | {'; '.join(cells)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
