"""Which objects can carry another at all: a bound on the count a tower of them reaches.

    python benchmarks/carriers.py OBJECTS [--subsets RESULTS.jsonl] [--base-poses 4]
        [--checks 12] [--seed 0] [--workers 2]

A tower of n objects has n - 1 objects that each carry the one above. For every object of
OBJECTS, in each of its ``--base-poses`` standing poses on the ground (the ``verified``
planner's base candidates, its random samples and resting poses, in the order of the paper's
cost, leaving out any whose up axis in the object's frame is within 10 degrees of one already
tried), the ``verified`` planner's layer search with the rocks' settings looks for an object
of the whole set that stands on it: the candidates of every other object, up to ``--checks``
of them (three times the planner's 4) built as verify builds them, nominally and in 4 builds
under 2.5 mm / 2.5 degree placement errors, and a tower of two that passes built 10 more
times under the same errors, of which 9 must stand (the planner's confirmation). An object
on which nothing passes is not a carrier.

The table gives, per object, its flatness (``planning/resting.py``), whether it carries, and
what stood on it. With ``--subsets`` (a sweep's results file) it also gives, per subset drawn
in that sweep, how many of its objects carry something of the whole set, that count plus one
(the bound), and the count of each planner's plan there. The bound holds as far as this search
sees: an object placed on a tower rests in poses a plane does not give it, and a search wider
than this one may find a carrier it missed; a carrier of the whole set may carry nothing of the
subset, so the bound is loose the other way.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from stackplan.assets.objectdef import ObjectDef, load_object_set
from stackplan.errors import StackplanError
from stackplan.experiments.results import read_results
from stackplan.planning.paper import trial_placement
from stackplan.planning.parallel import make_evaluator
from stackplan.planning.registry import make_planner
from stackplan.planning.resting import flatness
from stackplan.planning.stack import Level
from stackplan.planning.verified import VerifiedPlanner, VerifiedSearch, object_poses

#: Base poses whose up axes (in the object's frame) are closer than this are one pose.
SAME_POSE_DEG = 10.0

_objects: list[ObjectDef] = []
_poses: dict[str, Any] = {}


def _load(root: str) -> None:
    """Worker set-up: the objects and their resting poses, once per process."""
    global _objects, _poses
    _objects = list(load_object_set(root).objects)
    _poses = object_poses(_objects)


def census(
    index: int, within: tuple[str, ...] | None, base_poses: int, checks: int, seed: int
) -> dict[str, Any]:
    """Does object ``index`` carry another of ``within`` (ids; ``None``: the whole set), in
    one of its ``base_poses`` standing poses on the ground? Its record: flatness, the poses
    tried and what stood on it."""
    base = _objects[index]
    planner = make_planner("verified", {"stones": "rocks", "checks": checks, "workers": 1})
    assert isinstance(planner, VerifiedPlanner)
    check = planner.check.for_stones("rocks")
    rng = np.random.default_rng([seed, index])
    record: dict[str, Any] = {
        "object": base.id,
        "flatness": flatness(_poses[base.id], base.volume_m3),
        "poses_tried": 0,
        "carries": None,
    }
    others = [obj for obj in _objects if obj.id != base.id and (within is None or obj.id in within)]
    with make_evaluator(planner.paper, simulation=planner.simulation) as evaluator:
        search = VerifiedSearch(
            _objects,
            paper=planner.paper,
            check=check,
            simulation=planner.simulation,
            rng=rng,
            evaluator=evaluator,
            poses=_poses,
        )
        ground = search.new_frame([], [base])
        search.expand(ground, len(ground.tasks[0].rotations), 0)
        ups: list[np.ndarray] = []
        for item in ground.ranked:
            if record["poses_tried"] >= base_poses:
                break
            placement = trial_placement(base, item.trial, 0)
            up = placement.pose.rotation.inv().apply([0.0, 0.0, 1.0])
            if any(np.degrees(np.arccos(np.clip(up @ u, -1.0, 1.0))) < SAME_POSE_DEG for u in ups):
                continue
            ups.append(up)
            tower = search.stands([placement], [base])
            if tower is None:
                continue
            record["poses_tried"] += 1
            level = Level(obj=base, pose=item.trial.cost.pose, support=item.trial.cost.support)
            frame = search.new_frame([level], others)
            while (found := search.next_standing(frame, list(tower), [base], [level])) is not None:
                chosen, pair = found
                top = frame.remaining[chosen.index]
                # the planner's final confirmation of the tower of two
                if search.stands_noisy(
                    pair, [base, top], check.confirm_trials, check.confirm_standing
                ):
                    record["carries"] = {
                        "object": top.id,
                        "base_pose": record["poses_tried"],
                        "checks": frame.checked,
                    }
                    return record
    return record


def read_subsets(path: Path) -> tuple[dict[int, list[str]], dict[int, dict[str, int]]]:
    """The subsets of the sweep in ``path`` (its objects per repeat) and every planner's count
    on each (by label)."""
    objects: dict[int, list[str]] = {}
    counts: dict[int, dict[str, int]] = defaultdict(dict)
    for record in read_results(path):
        counts[record.repeat][record.planner] = record.count
        objects[record.repeat] = list(record.objects)
    if not objects:
        raise StackplanError(f"{path}: no results records")
    return objects, counts


def record_row(record: dict[str, Any]) -> str:
    """One object's census as table cells."""
    c = record["carries"]
    cells = ["no", "", ""] if c is None else [c["object"], str(c["base_pose"]), str(c["checks"])]
    return f"{record['object']} | {record['flatness']:.2f} | {record['poses_tried']} | " + (
        " | ".join(cells)
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("objects", type=Path, help="objects folder (stackplan preprocess)")
    parser.add_argument(
        "--subsets", type=Path, help="a sweep's results file: census within each of its subsets"
    )
    parser.add_argument("--base-poses", type=int, default=4, help="standing base poses tried")
    parser.add_argument("--checks", type=int, default=12, help="towers of two built per pose")
    parser.add_argument("--seed", type=int, default=0, help="seed of the searches")
    parser.add_argument("--workers", type=int, default=2, help="objects searched at a time")
    args = parser.parse_args()
    try:
        if min(args.base_poses, args.checks, args.workers) < 1 or args.seed < 0:
            raise StackplanError("--base-poses, --checks and --workers must be >= 1, --seed >= 0")
        ids = load_object_set(args.objects).ids
        if args.subsets is None:
            subsets, counts = {0: list(ids)}, {}
        else:
            subsets, counts = read_subsets(args.subsets)
            unknown = sorted({i for s in subsets.values() for i in s} - set(ids))
            if unknown:
                raise StackplanError(f"{args.subsets}: objects not in {args.objects}: {unknown}")
        jobs = [
            (repeat, ids.index(obj), None if args.subsets is None else tuple(subset))
            for repeat, subset in sorted(subsets.items())
            for obj in subset
        ]
        with ProcessPoolExecutor(
            max_workers=args.workers, initializer=_load, initargs=(str(args.objects),)
        ) as pool:
            futures = [
                pool.submit(census, index, within, args.base_poses, args.checks, args.seed)
                for _, index, within in jobs
            ]
            with tqdm(total=len(futures), desc="carriers", unit="stone") as bar:
                for _ in as_completed(futures):
                    bar.update()
            records = [future.result() for future in futures]
    except StackplanError as exc:
        parser.exit(2, f"carriers: error: {exc}\n")
    by_subset: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for (repeat, _, _), record in zip(jobs, records, strict=True):
        by_subset[repeat].append(record)
    if args.subsets is None:
        print("| object | flatness | base poses tried | carries | on pose | checks |")
        print("|---|---|---|---|---|---|")
        for record in records:
            print(f"| {record_row(record)} |")
        carriers = sum(r["carries"] is not None for r in records)
        print(f"\n{carriers} of {len(records)} objects carry another of the set.")
        return 0
    print("| subset | object | flatness | base poses tried | carries | on pose | checks |")
    print("|---|---|---|---|---|---|---|")
    for repeat, subset_records in sorted(by_subset.items()):
        for record in subset_records:
            print(f"| {repeat} | {record_row(record)} |")
    labels = sorted({label for per in counts.values() for label in per})
    print(f"\n| subset | carriers | bound | {' | '.join(labels)} |")
    print("|---|---|---|" + "---|" * len(labels))
    bounds = []
    for repeat, subset_records in sorted(by_subset.items()):
        carriers = sum(r["carries"] is not None for r in subset_records)
        bounds.append(carriers + 1)
        cells = [str(counts[repeat].get(label, "")) for label in labels]
        print(f"| {repeat} | {carriers} | {carriers + 1} | {' | '.join(cells)} |")
    print(f"\nbound: median {statistics.median(bounds):g}, largest {max(bounds)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
