"""Speed of the paper planner's candidate evaluation loop, before and after, in one run.

On a fixed generated set of 10 rocks (``stackplan rocks --count 10 --seed 1``, preprocessed
with the default parameters and cached) this plans the paper's tower (greedy planner, paper
configuration, 10 samples per object) for each seed in several ways and prints tables:

1. the physics floor: the CPU cost of one simulation step in the situations a candidate meets;
2. one tower per seed and way: wall and CPU seconds, candidate evaluations and simulation steps
   per second, and whether the plan is identical to the unoptimised serial run's:

   - ``before``: the loop as it was before issue 6 (a ``saveState`` per candidate), serial;
   - ``serial``: the loop now (the state saved once per object), one process;
   - ``parallel``: ``workers`` processes (this one and spawned workers, each with its own
     world), started for the tower as ``stackplan plan --planner greedy --param workers=N`` does;
   - ``early``: serial with the early stop (``--param early_stop=true``, not the paper);
   - ``parallel+early``: both;

3. where the time goes (the pybullet calls timed by category, the rest is Python);
4. how close a candidate's cost is to the physics floor (steps it simulates x one step's cost);
5. how often the early stop changes a decision: every candidate of the full runs re-evaluated
   with early stopping on the same stacks (rocks, and a stack of boxes whose candidates land
   on other objects), candidate by candidate and layer by layer.

The machine may be shared: the load average is printed with every measurement, and CPU
seconds (which contention hardly changes) beside the wall seconds (which it does). On a
loaded machine the kernel's fair scheduler gives each login session a share of the cores,
however many processes it runs, so a wall-clock parallel speed-up shows only when cores are
free. Table 2 also gives the parallel run's projected wall time on an idle machine: the
serial run's per-object CPU times scheduled on ``workers`` processes as the evaluator does.

    python benchmarks/eval_bench.py                  # about 2 CPU minutes; seeds 0 1
    python benchmarks/eval_bench.py --seeds 0 --workers 2 --out eval_bench.json
    python benchmarks/eval_bench.py --objects DIR    # another objects set
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import resource
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

import stackplan.physics.world as world_module
from stackplan.assets import ObjectSet, load_object_set, write_convex_set
from stackplan.fileio import atomic_write_json
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams, World
from stackplan.planning.base import PlanResult
from stackplan.planning.paper import (
    PaperParams,
    Trial,
    evaluate_candidate,
    evaluate_object,
    next_best_pose_search,
    pose_above,
)
from stackplan.planning.parallel import (
    ObjectTask,
    ProcessEvaluator,
    SerialEvaluator,
    TrialCallback,
)
from stackplan.planning.stack import Candidate, Stack, ground_support

#: pybullet calls by what they are for (the profile's categories).
CATEGORIES = {
    "stepSimulation": "stepping",
    "getContactPoints": "contact queries",
    "getClosestPoints": "contact queries",
    "getBasePositionAndOrientation": "state queries",
    "getBaseVelocity": "state queries",
    "saveState": "state save/restore",
    "restoreState": "state save/restore",
    "removeState": "state save/restore",
    "changeDynamics": "body changes",
    "resetBasePositionAndOrientation": "body changes",
    "resetBaseVelocity": "body changes",
    "loadURDF": "loading",
    "resetSimulation": "loading",
    "removeBody": "loading",
    "createCollisionShape": "loading",
    "createMultiBody": "loading",
    "getMeshData": "loading",
}
ORDER = (
    "stepping",
    "contact queries",
    "state queries",
    "state save/restore",
    "body changes",
    "loading",
    "other pybullet",
)


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.1f}/{five:.1f}"


def cpu_seconds() -> tuple[float, float]:
    """(this process, its waited-for children) CPU seconds, user + system."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


# -- the objects ---------------------------------------------------------------------------
def bench_set(cache: Path) -> ObjectSet:
    """The fixed 10-rock set: ``stackplan rocks --count 10 --seed 1``, then preprocessed."""
    from stackplan.geometry.rocks import SceneParams, scene_file_bytes
    from stackplan.preprocess import preprocess_scan

    root = cache / "bench" / "rocks10-seed1"
    if (root / "objects.json").is_file():
        return load_object_set(root)
    print(f"preprocessing the benchmark set into {root} (once; a few CPU minutes)", flush=True)
    root.parent.mkdir(parents=True, exist_ok=True)
    scan = root.parent / "rocks10-seed1.obj"
    scan.write_bytes(scene_file_bytes(SceneParams(count=10), seed=1, suffix=".obj"))
    return preprocess_scan(scan, root, cache_dir=cache / "objects").objects


# -- instrumentation -----------------------------------------------------------------------
class Profile:
    """CPU nanoseconds and calls per pybullet function, for the timed client."""

    def __init__(self) -> None:
        self.ns: Counter[str] = Counter()
        self.calls: Counter[str] = Counter()


@contextlib.contextmanager
def instrumented() -> Iterator[Profile]:
    """Every World made inside the block times its pybullet calls (thread CPU time)."""
    profile = Profile()
    clock = time.thread_time_ns
    original = world_module.BulletClient

    class TimedClient(original):  # type: ignore[misc, valid-type]
        def __getattr__(self, name: str) -> Any:
            function = super().__getattr__(name)
            if not callable(function):
                return function

            def timed(*args: Any, **kwargs: Any) -> Any:
                start = clock()
                try:
                    return function(*args, **kwargs)
                finally:
                    profile.ns[name] += clock() - start
                    profile.calls[name] += 1

            return timed

    world_module.BulletClient = TimedClient
    try:
        yield profile
    finally:
        world_module.BulletClient = original


def timer_overhead_ns(repeats: int = 20000) -> float:
    """CPU nanoseconds the timing wrapper adds to one call (two clock reads and the wrapper)."""
    clock = time.thread_time_ns
    sink: Counter[str] = Counter()

    def nothing() -> None:
        return None

    def timed() -> None:
        start = clock()
        try:
            return nothing()
        finally:
            sink["x"] += clock() - start

    start = time.process_time_ns()
    for _ in range(repeats):
        timed()
    wrapped = time.process_time_ns() - start
    start = time.process_time_ns()
    for _ in range(repeats):
        nothing()
    return (wrapped - (time.process_time_ns() - start)) / repeats


# -- evaluators ----------------------------------------------------------------------------
class ReferenceEvaluator:
    """The evaluation loop as it was before issue 6: a World.snapshot (saveState) per candidate."""

    workers = 1

    def __init__(self, params: PaperParams, simulation: SimParams | None = None) -> None:
        self.params = params
        self.world = World(simulation)

    def evaluate(
        self, tasks: Sequence[ObjectTask], *, on_trial: TrialCallback | None = None
    ) -> list[list[Trial]]:
        results = []
        params, world = self.params, self.world
        for index, task in enumerate(tasks):
            world.reset()
            stack = Stack(
                world,
                task.levels,
                ground=ground_support(params.ground_half_width_m),
                support_mode=params.stack_support,
            )
            trials = []
            with Candidate(world, task.obj) as candidate:
                for sample, rotation in enumerate(task.rotations):
                    pose = pose_above(world, stack, candidate.body, rotation, params=params)
                    validity, cost = evaluate_candidate(
                        world, stack, candidate, pose, params=params
                    )
                    trials.append(Trial(sample, pose, validity, cost))
                    if on_trial is not None:
                        on_trial(index, trials[-1])
            results.append(trials)
        return results

    def close(self) -> None:
        self.world.close()


@dataclass
class Recording:
    """What a recording evaluator saw: every layer's tasks, trials and per-object CPU time."""

    layers: list[tuple[list[ObjectTask], list[list[Trial]], list[float]]] = field(
        default_factory=list
    )


class RecordingEvaluator(SerialEvaluator):
    """The serial evaluator, keeping every task, its trials and its CPU seconds."""

    def __init__(self, params: PaperParams, recording: Recording) -> None:
        super().__init__(params, evaluate_object)
        self.recording = recording

    def evaluate(
        self, tasks: Sequence[ObjectTask], *, on_trial: TrialCallback | None = None
    ) -> list[list[Trial]]:
        results, seconds = [], []
        for task in tasks:
            start = time.process_time()
            results.extend(super().evaluate([task]))
            seconds.append(time.process_time() - start)
        self.recording.layers.append((list(tasks), results, seconds))
        return results


# -- one tower -----------------------------------------------------------------------------
@dataclass
class Run:
    way: str
    seed: int
    wall_s: float
    cpu_s: float
    result: PlanResult
    load: str

    @property
    def candidates(self) -> int:
        return sum(record.candidates for record in self.result.trace)

    @property
    def steps(self) -> int:
        return sum(int(record.extra.get("steps", 0)) for record in self.result.trace)


def plan_tower(
    objects: ObjectSet,
    seed: int,
    params: PaperParams,
    *,
    way: str,
    evaluator: Any = None,
    close: Callable[[], None] | None = None,
) -> Run:
    """The tower ``stackplan plan OBJECTS --seed S`` plans (all objects, manifest order).

    ``close`` (an evaluator's, called after the clock stops) makes its worker processes exit,
    so that their CPU time is counted.
    """
    _, plan_rng = np.random.default_rng(seed).spawn(2)
    before, load_before = cpu_seconds(), load()
    start = time.perf_counter()
    result = next_best_pose_search(
        objects.objects, rng=plan_rng, params=params, evaluator=evaluator
    )
    wall = time.perf_counter() - start
    if close is not None:
        close()
    after = cpu_seconds()
    cpu = (after[0] - before[0]) + (after[1] - before[1])
    return Run(way, seed, wall, cpu, result, f"{load_before} -> {load()}")


def same_plan(a: PlanResult, b: PlanResult) -> bool:
    """Identical placements (ids, poses, costs, bit for bit) and status."""
    if a.status != b.status or len(a.placements) != len(b.placements):
        return False
    for p, q in zip(a.placements, b.placements, strict=True):
        if p.object_id != q.object_id or p.cost != q.cost:
            return False
        if not (np.array_equal(p.pose.position, q.pose.position)):
            return False
        if not np.array_equal(p.pose.quaternion_xyzw, q.pose.quaternion_xyzw):
            return False
    return True


def projected_parallel_wall(
    seconds_per_layer: list[list[float]], workers: int, start_s: float
) -> float:
    """Makespan of the per-object CPU times on ``workers`` processes, as ProcessEvaluator runs.

    This process takes tasks from the back of each layer's queue, the workers from the front
    (they join after ``start_s``, their start-up, in the first layer only).
    """
    total = 0.0
    for layer, seconds in enumerate(seconds_per_layer):
        free = [0.0] + [start_s if layer == 0 else 0.0] * (workers - 1)
        front, back = 0, len(seconds) - 1
        while front <= back:
            who = min(range(workers), key=lambda w: (free[w], w))
            if who == 0:
                free[0] += seconds[back]
                back -= 1
            else:
                free[who] += seconds[front]
                front += 1
        total += max(free)
    return total


def worker_start_seconds() -> float:
    """CPU seconds a spawned worker needs before its first task (imports and its world)."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    before = cpu_seconds()[1]
    process = context.Process(target=_start_worker)
    process.start()
    process.join()
    return cpu_seconds()[1] - before


def _start_worker() -> None:
    from stackplan.planning.parallel import _init_worker

    _init_worker(PaperParams(), SimParams())


# -- the physics floor ---------------------------------------------------------------------
def step_costs(objects: ObjectSet, repeats: int = 2000) -> list[tuple[str, float, int]]:
    """CPU microseconds per step (best of 3) in the situations a candidate meets."""
    rows = []
    obj = max(objects.objects, key=lambda o: o.mass_kg)
    small = min(objects.objects, key=lambda o: o.mass_kg)
    situations: list[tuple[str, Callable[[World], None]]] = []

    def on_ground(definition: str) -> Callable[[World], None]:
        def build(world: World) -> None:
            world.add(small, definition=definition, pose=Pose([0, 0, 0.3], [0, 0, 0, 1]))

        return build

    def on_frozen_rock(world: World) -> None:
        base = world.add(obj, pose=Pose([0, 0, 0.5], [0, 0, 0, 1]))
        world.step(600)
        world.set_static(base, True)
        top = world.aabb(base)[1][2]
        world.add(small, pose=Pose([*world.pose(base).position[:2], top + 0.1], [0, 0, 0, 1]))

    situations.append(("rock on the ground, convex (validity, layer 0)", on_ground("convex")))
    situations.append(("rock on the ground, full (cost, layer 0)", on_ground("full")))
    situations.append(("rock on a frozen rock, convex (validity, layer 1)", on_frozen_rock))
    for name, build in situations:
        with World() as world:
            build(world)
            world.step(600)  # settled: contacts as during most of a candidate's steps
            contacts = len(world.client.getContactPoints())
            best = math.inf
            for _ in range(3):
                start = time.process_time()
                world.step(repeats)
                best = min(best, (time.process_time() - start) / repeats)
            rows.append((name, best * 1e6, contacts))
    return rows


# -- early stop: decisions -----------------------------------------------------------------
@dataclass
class Agreement:
    candidates: int = 0
    validity_differs: int = 0
    layers: int = 0
    choice_differs: int = 0
    full_steps: int = 0
    early_steps: int = 0
    full_cpu_s: float = 0.0
    early_cpu_s: float = 0.0
    cost_rel: list[float] = field(default_factory=list)
    regret: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def choice(results: list[list[Trial]]) -> tuple[int, int] | None:
    """(object index, sample) of the paper's choice: least finite cost, first on ties."""
    best, least = None, math.inf
    for index, trials in enumerate(results):
        for trial in trials:
            if trial.validity and trial.cost is not None and trial.cost.cost < least:
                best, least = (index, trial.sample), trial.cost.cost
    return best


def trial_steps(trials: list[Trial]) -> int:
    return sum(t.validity.steps + (t.cost.steps if t.cost else 0) for t in trials)


def compare_early(recording: Recording, early: PaperParams, agreement: Agreement) -> None:
    """Re-evaluate every recorded task with ``early`` and compare with the full run."""
    with SerialEvaluator(early, evaluate_object) as evaluator:
        for tasks, full, seconds in recording.layers:
            quick, quick_seconds = [], []
            for task in tasks:
                start = time.process_time()
                quick.extend(evaluator.evaluate([task]))
                quick_seconds.append(time.process_time() - start)
            agreement.layers += 1
            agreement.full_cpu_s += sum(seconds)
            agreement.early_cpu_s += sum(quick_seconds)
            for task, a, b in zip(tasks, full, quick, strict=True):
                agreement.full_steps += trial_steps(a)
                agreement.early_steps += trial_steps(b)
                for x, y in zip(a, b, strict=True):
                    agreement.candidates += 1
                    if bool(x.validity) != bool(y.validity):
                        agreement.validity_differs += 1
                        agreement.notes.append(
                            f"{task.obj.id} sample {x.sample} on {len(task.levels)} objects: "
                            f"full {x.validity.reason} / early {y.validity.reason}"
                        )
                    if x.cost is not None and y.cost is not None and math.isfinite(x.cost.cost):
                        agreement.cost_rel.append(abs(y.cost.cost - x.cost.cost) / x.cost.cost)
            mine, theirs = choice(full), choice(quick)
            if mine != theirs:
                agreement.choice_differs += 1
                regret = math.inf
                if mine is not None and theirs is not None:
                    chosen = full[mine[0]][mine[1]].cost
                    other = full[theirs[0]][theirs[1]].cost
                    if chosen is not None and other is not None:
                        regret = other.cost / chosen.cost - 1.0
                agreement.regret.append(regret)
                agreement.notes.append(
                    f"layer on {len(tasks[0].levels)} objects: full chose (object, sample) "
                    f"{mine}, early {theirs}, whose full-run cost is {regret:+.1%} off the best"
                )


def box_set(root: Path) -> ObjectSet:
    """Five 10 x 10 x 5 cm boxes: the paper's planner stacks them, so candidates land on boxes."""
    write_convex_set(root, {f"box{i}": trimesh.creation.box([0.1, 0.1, 0.05]) for i in range(5)})
    return load_object_set(root)


# -- printing ------------------------------------------------------------------------------
def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    text = [[str(h) for h in headers]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in text) for i in range(len(headers))]
    lines = [
        "  ".join(
            c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in text
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=Path, default=None, help="objects set (default: rocks10)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="towers' seeds")
    parser.add_argument("--workers", type=int, default=2, help="processes of the parallel runs")
    parser.add_argument("--samples", type=int, default=10, help="samples per object (paper: 10)")
    parser.add_argument("--skip-boxes", action="store_true", help="no boxes in the early check")
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args(argv)

    from stackplan.preprocess import default_cache_dir

    objects = load_object_set(args.objects) if args.objects else bench_set(default_cache_dir())
    full = PaperParams(n_samples=args.samples)
    early = replace(full, early_stop=True)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"machine: {cores} cores ({os.uname().machine}), load average {load()} (1/5 min); "
        f"objects: {objects.root} ({len(objects)}); paper configuration, {args.samples} "
        f"samples per object; seeds {args.seeds}; {args.workers} processes in parallel runs",
        flush=True,
    )
    report: dict[str, Any] = {
        "machine": {"cores": cores, "load_start": os.getloadavg()},
        "objects": str(objects.root),
        "seeds": args.seeds,
        "workers": args.workers,
        "params": full.to_dict(),
    }

    # 1. the physics floor
    floor_rows = step_costs(objects)
    print("\n1. one simulation step (CPU microseconds, best of 3 x 2000 steps)")
    print(
        table(
            ["situation", "us/step", "contact points"],
            [(n, f"{us:.1f}", c) for n, us, c in floor_rows],
        )
    )
    report["step_us"] = {n: us for n, us, _ in floor_rows}

    # 2. towers
    runs: list[Run] = []
    recordings: dict[int, Recording] = {}
    early_recordings: dict[int, Recording] = {}
    for seed in args.seeds:
        reference = ReferenceEvaluator(full)
        runs.append(plan_tower(objects, seed, full, way="before", evaluator=reference))
        reference.close()
        recordings[seed] = Recording()
        with RecordingEvaluator(full, recordings[seed]) as recorder:
            runs.append(plan_tower(objects, seed, full, way="serial", evaluator=recorder))
        parallel = replace(full, workers=args.workers)
        runs.append(plan_tower(objects, seed, parallel, way="parallel"))
        warm = ProcessEvaluator(parallel, evaluate_object, workers=args.workers)
        warm.warm_up()
        runs.append(
            plan_tower(
                objects, seed, parallel, way="parallel, warm", evaluator=warm, close=warm.close
            )
        )
        early_recordings[seed] = Recording()
        with RecordingEvaluator(early, early_recordings[seed]) as recorder:
            runs.append(plan_tower(objects, seed, early, way="early", evaluator=recorder))
        runs.append(
            plan_tower(objects, seed, replace(early, workers=args.workers), way="parallel+early")
        )
        for run in runs[-6:]:
            print(
                f"  seed {seed} {run.way:<15} {run.wall_s:6.1f} s wall {run.cpu_s:6.1f} s CPU"
                f"  load {run.load}",
                flush=True,
            )
    start_s = worker_start_seconds()
    for run in runs:
        if run.way == "parallel, warm":
            run.cpu_s -= start_s * (args.workers - 1)  # its workers' start, before the tower
    ways = ["before", "serial", "parallel", "parallel, warm", "early", "parallel+early"]
    rows = []
    summary: dict[str, Any] = {}
    base = {
        seed: next(r for r in runs if r.seed == seed and r.way == "before") for seed in args.seeds
    }
    for way in ways:
        mine = [r for r in runs if r.way == way]
        wall = sum(r.wall_s for r in mine) / len(mine)
        cpu = sum(r.cpu_s for r in mine) / len(mine)
        candidates = sum(r.candidates for r in mine)
        steps = sum(r.steps for r in mine)
        base_wall = sum(base[r.seed].wall_s for r in mine) / len(mine)
        identical = all(same_plan(r.result, base[r.seed].result) for r in mine)
        summary[way] = {
            "wall_s": wall,
            "cpu_s": cpu,
            "candidates_per_wall_s": candidates / sum(r.wall_s for r in mine),
            "candidates_per_cpu_s": candidates / sum(r.cpu_s for r in mine),
            "steps_per_wall_s": steps / sum(r.wall_s for r in mine),
            "steps_per_cpu_s": steps / sum(r.cpu_s for r in mine),
            "wall_vs_before": wall / base_wall,
            "identical_to_before": identical,
            "towers": [
                {
                    "seed": r.seed,
                    "wall_s": r.wall_s,
                    "cpu_s": r.cpu_s,
                    "count": len(r.result.placements),
                    "candidates": r.candidates,
                    "steps": r.steps,
                    "load": r.load,
                }
                for r in mine
            ],
        }
        rows.append(
            (
                way,
                f"{wall:.1f}",
                f"{cpu:.1f}",
                f"{summary[way]['candidates_per_wall_s']:.1f}",
                f"{summary[way]['candidates_per_cpu_s']:.1f}",
                f"{summary[way]['steps_per_wall_s'] / 1000:.1f}",
                f"{summary[way]['steps_per_cpu_s'] / 1000:.1f}",
                f"{wall / base_wall:.0%}",
                "yes" if identical else "no",
            )
        )

    def projection(recorded: dict[int, Recording], start: float = start_s) -> float:
        """Projected idle-machine parallel wall seconds, summed over the seeds."""
        return sum(
            projected_parallel_wall([s for _, _, s in recorded[seed].layers], args.workers, start)
            for seed in args.seeds
        )

    def serial_seconds(recorded: dict[int, Recording]) -> float:
        return sum(sum(map(sum, (s for _, _, s in recorded[seed].layers))) for seed in args.seeds)

    before_cpu = sum(base[seed].cpu_s for seed in args.seeds)
    projected_ratio = projection(recordings) / serial_seconds(recordings)
    projected_warm = projection(recordings, 0.0) / serial_seconds(recordings)
    projected_both = before_cpu / projection(early_recordings)
    projected_both_warm = before_cpu / projection(early_recordings, 0.0)
    print(f"\n2. one tower per seed (mean over seeds {args.seeds}); load now {load()}")
    print(
        table(
            [
                "way",
                "wall s",
                "CPU s",
                "cand/s wall",
                "cand/CPU s",
                "ksteps/s wall",
                "ksteps/CPU s",
                "wall vs before",
                "same plan",
            ],
            rows,
        )
    )
    counts = {r.seed: len(r.result.placements) for r in runs if r.way == "before"}
    print(
        f"   towers (objects placed, before): {counts}; a spawned worker needs {start_s:.1f} CPU s "
        f"to start; parallel on an idle machine (serial per-object CPU times scheduled on "
        f"{args.workers} processes): parallel {projected_ratio:.0%} of serial "
        f"({projected_warm:.0%} with warm workers), parallel+early {projected_both:.2f}x faster "
        f"than before ({projected_both_warm:.2f}x warm)"
    )
    summary["projected_idle_parallel_vs_serial"] = projected_ratio
    summary["projected_idle_parallel_warm_vs_serial"] = projected_warm
    summary["projected_idle_parallel_early_speedup"] = projected_both
    summary["projected_idle_parallel_early_warm_speedup"] = projected_both_warm
    summary["worker_start_cpu_s"] = start_s
    report["towers"] = summary

    # 3. + 4. profile and floor
    overhead_ns = timer_overhead_ns()
    print(
        f"\n3. where the CPU time goes (instrumented serial runs, seed {args.seeds[0]}; the "
        f"timer's own {overhead_ns:.0f} ns per call taken out of the total)"
    )
    profile_rows, profile_report, floor_report = [], {}, {}
    for way, params in (("before", full), ("serial", full), ("early", early)):
        with instrumented() as profile:
            start = time.thread_time()
            reference = ReferenceEvaluator(full) if way == "before" else None
            run = plan_tower(objects, args.seeds[0], params, way=way, evaluator=reference)
            if reference is not None:
                reference.close()
            total = time.thread_time() - start - sum(profile.calls.values()) * overhead_ns / 1e9
        by_category: Counter[str] = Counter()
        for name, ns in profile.ns.items():
            by_category[CATEGORIES.get(name, "other pybullet")] += ns / 1e9
        python = total - sum(by_category.values())
        shares = {c: by_category[c] for c in ORDER} | {"Python": python}
        profile_report[way] = {"total_cpu_s": total, **shares, "calls": dict(profile.calls)}
        profile_rows.append((way, f"{total:.2f}", *(f"{v / total:.0%}" for v in shares.values())))
        step_us = by_category["stepping"] / max(profile.calls["stepSimulation"], 1) * 1e6
        floor_ms = run.steps / run.candidates * step_us / 1e3
        per_candidate_ms = total / run.candidates * 1e3
        timed = [r for r in runs if r.seed == args.seeds[0] and r.way == way]
        floor_report[way] = {
            "candidates": run.candidates,
            "steps_per_candidate": run.steps / run.candidates,
            "step_us": step_us,
            "per_candidate_ms": per_candidate_ms,
            "floor_ms": floor_ms,
            "ratio": per_candidate_ms / floor_ms,
            "uninstrumented_ms": timed[0].cpu_s / timed[0].candidates * 1e3,
        }
        floor_report[way]["uninstrumented_ratio"] = (
            floor_report[way]["uninstrumented_ms"] / floor_ms
        )
    print(table(["run", "CPU s", *ORDER, "Python"], profile_rows))
    print(
        "\n4. per-candidate CPU cost against the physics floor, the steps it simulates x one "
        "step's cost (both from the instrumented run; the uninstrumented run's cost beside)"
    )
    print(
        table(
            [
                "run",
                "candidates",
                "steps/cand",
                "us/step",
                "floor ms/cand",
                "actual ms/cand",
                "ratio",
                "uninstrumented ms/cand",
                "its ratio",
            ],
            [
                (
                    w,
                    f["candidates"],
                    f"{f['steps_per_candidate']:.0f}",
                    f"{f['step_us']:.1f}",
                    f"{f['floor_ms']:.1f}",
                    f"{f['per_candidate_ms']:.1f}",
                    f"{f['ratio']:.2f}x",
                    f"{f['uninstrumented_ms']:.1f}",
                    f"{f['uninstrumented_ratio']:.2f}x",
                )
                for w, f in floor_report.items()
            ],
        )
    )
    report["profile"] = profile_report
    report["floor"] = floor_report

    # 5. early stop against the full run
    print(f"\n5. early stop against the full run, same stacks and orientations; load {load()}")
    agreements: dict[str, Agreement] = {}
    settings = {
        "default": early,
        "looser": replace(early, settle_steps=30, settle_speed_m_s=0.005, settle_spin_rad_s=0.05),
    }
    print(
        "   early stop settings: default (settled = 60 steps at < 2 mm/s and < 0.02 rad/s), "
        "looser (30 steps at < 5 mm/s and < 0.05 rad/s)"
    )
    for setting, params in settings.items():
        rocks = Agreement()
        for seed in args.seeds:
            compare_early(recordings[seed], params, rocks)
        agreements[f"rocks10 seeds {args.seeds}, {setting}"] = rocks
    if not args.skip_boxes:
        with tempfile.TemporaryDirectory() as tmp:
            boxes = box_set(Path(tmp) / "boxes")
            recording = Recording()
            with RecordingEvaluator(full, recording) as recorder:
                _, rng = np.random.default_rng(0).spawn(2)
                next_best_pose_search(boxes.objects, rng=rng, params=full, evaluator=recorder)
            box_agreement = Agreement()
            compare_early(recording, early, box_agreement)
            agreements["5 boxes seed 0, default"] = box_agreement
    rows = []
    for name, a in agreements.items():
        rel = np.array(a.cost_rel) if a.cost_rel else np.zeros(1)
        rows.append(
            (
                name,
                a.candidates,
                a.validity_differs,
                f"{a.layers}",
                a.choice_differs,
                f"{a.full_steps / a.early_steps:.2f}x",
                f"{a.full_cpu_s / a.early_cpu_s:.2f}x",
                f"{np.median(rel):.1e}/{rel.max():.1e}",
                f"{max(a.regret):+.1%}" if a.regret else "-",
            )
        )
    print(
        table(
            [
                "set",
                "candidates",
                "validity differs",
                "layers",
                "choice differs",
                "fewer steps",
                "less CPU",
                "cost rel. diff median/max",
                "worst regret",
            ],
            rows,
        )
    )
    print(
        "   regret: how much worse (full-run cost) the early stop's choice is than the full "
        "run's, in layers where they differ"
    )
    for name, a in agreements.items():
        for note in a.notes[:10]:
            print(f"   {name}: {note}")
    report["early_stop"] = {
        name: {
            "candidates": a.candidates,
            "validity_differs": a.validity_differs,
            "layers": a.layers,
            "choice_differs": a.choice_differs,
            "steps_ratio": a.full_steps / a.early_steps,
            "cpu_ratio": a.full_cpu_s / a.early_cpu_s,
            "cost_rel_median": float(np.median(a.cost_rel)) if a.cost_rel else 0.0,
            "cost_rel_max": float(np.max(a.cost_rel)) if a.cost_rel else 0.0,
            "regret": a.regret,
            "notes": a.notes,
        }
        for name, a in agreements.items()
    }
    before = summary["before"]
    parallel_share = summary["parallel"]["wall_s"] / summary["serial"]["wall_s"]
    warm_share = summary["parallel, warm"]["wall_s"] / summary["serial"]["wall_s"]
    print(
        f"\nsummary (load {load()}): parallel {parallel_share:.0%} of the serial wall time "
        f"measured ({warm_share:.0%} with warm workers; projected idle {projected_ratio:.0%}, "
        f"{projected_warm:.0%} warm), identical plans: "
        f"{'yes' if all(summary[w]['identical_to_before'] for w in ways[:4]) else 'NO'}; "
        f"parallel+early {before['wall_s'] / summary['parallel+early']['wall_s']:.2f}x faster "
        f"than before (wall; {projected_both:.2f}x projected idle); per-candidate CPU "
        f"{floor_report['serial']['uninstrumented_ratio']:.2f}x the physics floor "
        f"({floor_report['serial']['ratio']:.2f}x inside the instrumented run; before "
        f"{floor_report['before']['uninstrumented_ratio']:.2f}x and "
        f"{floor_report['before']['ratio']:.2f}x)"
    )
    report["machine"]["load_end"] = os.getloadavg()
    if args.out:
        atomic_write_json(args.out, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
