"""The paper's greedy planner against the stability planner, on the same generated rock sets.

Every run goes through the experiment runner (``stackplan experiment``): each planner gets the
same random subsets of one generated objects set and the same seeds, and every plan is judged
by ``stackplan verify``, without and with placement noise. Three sweeps:

* ``planners10``: subsets of 10 rocks (``--sets10`` of them), greedy with 30 samples per object
  (the issue's time reference), the default planner (``verified``: the paper's candidates
  judged by verify's build in the loop, with the rocks' default of two backtracks and the
  other towers found confirmed when the tallest is cut down), the same with one backtrack
  (``verified-b1``, the default before), none (``verified-b0``) and four (``verified-b4``),
  the stability planner (``stable``) and the flat-stones settings forced on rocks
  (``verified-flat``: ``stones`` ``"flat"``);
* ``planners25``: subsets of 25 rocks (``--sets25``), the same seven planners;
* ``ablation`` (with ``--ablation verified|stable``): the rungs of that planner, each adding
  one idea, on the first ``--ablation-sets`` subsets of 10;
* ``flat10`` (with ``--flat-sets N``): N subsets of 10 of a set of slabs only (``stackplan
  rocks --count 20 --seed 3 --kinds slab --ground``, or ``--flat-objects DIR``), greedy-30,
  ``verified`` with one and four backtracks (both take the flat-stones settings there by
  themselves), with the rocks' settings forced (``verified-rocks``), with the rocks' narrower
  margin of placement errors in the checks (``verified-margin-2.5``), with every build of a
  check from the ground up (``verified-ground-up``) and without the leveling yaws and the
  confirmation at each check (``verified-unlevelled``): how far the planners go where the
  stones offer flat tops, and what each of the flat-stones settings brings.

It prints one table (median and mean tower count, verify standing rate without noise and the
mean standing rate under noise, wall and CPU time per plan) and writes it, the per-sweep
reports and plots under ``--out`` (default ``docs/planners``). Results files are JSON lines in
``--work``; running the same command again resumes (finished runs are skipped).

    python benchmarks/planners_bench.py [--objects DIR] [--work DIR] [--sets10 10] [--sets25 3]
        [--ablation verified|stable] [--ablation-sets 5] [--flat-sets 0] [--flat-objects DIR]
        [--trials 10] [--workers 2] [--out docs/planners] [--carry-over LABELS]

After a change to a planner's parameters, every recorded run of that planner has a new
fingerprint and resuming refuses it; ``--carry-over LABELS`` re-runs the runs of the planners
labelled (comma-separated; ``SWEEP:LABEL`` names one sweep's) and keeps the others, given the
present fingerprints (see :func:`carry_over`: for a change that leaves the other planners'
plans as they were).

Without ``--objects`` a 40-rock scene is generated (``stackplan rocks``, seed 5) and
preprocessed into ``WORK/rocks40`` once.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from stackplan import __version__, library_versions
from stackplan.errors import StackplanError
from stackplan.experiments.config import PlannerEntry, SweepConfig
from stackplan.experiments.executors import make_executor
from stackplan.experiments.report import write_report
from stackplan.experiments.results import RunRecord, read_results
from stackplan.experiments.runner import run_sweep
from stackplan.fileio import atomic_write_text

log = logging.getLogger("planners_bench")

SCENE_SEED = 5
SCENE_COUNT = 40

#: The main comparison: the paper's planner at the issue's time reference, and ours.
MAIN = (
    PlannerEntry("greedy", "greedy-30", {"n_samples": 30}),
    PlannerEntry("verified", "verified", {}),  # the default: two backtracks on rocks, confirmed
    PlannerEntry("verified", "verified-b1", {"backtracks": 1}),
    PlannerEntry("verified", "verified-b0", {"backtracks": 0}),
    PlannerEntry("verified", "verified-b4", {"backtracks": 4}),
    PlannerEntry("stable", "stable", {}),
    # the flat-stones settings (re-targeting, large stones low, drops over the centre,
    # leveling yaws, each tower confirmed when checked, kept builds), forced on rocks
    PlannerEntry("verified", "verified-flat", {"stones": "flat"}),
)


#: Flat stones: the planners that matter on a set of slabs only. There the default takes the
#: flat-stones settings by itself; ``verified-rocks`` forces the rocks' settings, and each of
#: the others the flat-stones settings with one of them as the rocks have it: the checks'
#: placement errors of 2.5 mm / 2.5 degrees (``verified-margin-2.5``, the flat-stones
#: settings before the margin of 3), every build of a check from the ground up
#: (``verified-ground-up``), no leveling yaws and no confirmation at each check
#: (``verified-unlevelled``).
FLAT = (
    *(entry for entry in MAIN if entry.label in ("greedy-30", "verified", "verified-b4")),
    PlannerEntry("verified", "verified-rocks", {"stones": "rocks"}),
    PlannerEntry("verified", "verified-margin-2.5", {"noise_mm": 2.5, "noise_deg": 2.5}),
    PlannerEntry("verified", "verified-ground-up", {"chain_builds": False}),
    PlannerEntry("verified", "verified-unlevelled", {"level": "off", "confirm_each": False}),
)
FLAT_SEED = 3
FLAT_COUNT = 20


def ablation_rungs(planner: str) -> tuple[PlannerEntry, ...]:
    """Each rung adds one idea to the one before (see docs/planners.md)."""
    if planner == "verified":
        from stackplan.planning.verified import ABLATION

        return (
            PlannerEntry("greedy", "0-greedy-10", {}),
            *(PlannerEntry("verified", label, dict(values)) for label, values in ABLATION),
        )
    from stackplan.planning.beam import ABLATION as STABLE_ABLATION

    return tuple(PlannerEntry("stable", label, dict(values)) for label, values in STABLE_ABLATION)


def generated_set(args: argparse.Namespace, name: str, params: Any, seed: int) -> Path:
    """``WORK/NAME``: the objects of a generated scene (``SceneParams`` ``params``, ``seed``),
    preprocessed once with the default settings."""
    from stackplan.geometry.rocks import scene_file_bytes
    from stackplan.preprocess import preprocess_scan

    root = args.work / name
    if (root / "objects.json").is_file():
        return root
    args.work.mkdir(parents=True, exist_ok=True)
    scan = args.work / f"{name}.obj"
    scan.write_bytes(scene_file_bytes(params, seed=seed, suffix=".obj"))
    log.info("preprocessing %s (once)", scan)
    preprocess_scan(scan, root, workers=args.workers, cache_dir=args.work / "cache")
    return root


def objects_set(args: argparse.Namespace) -> Path:
    """The objects folder: ``--objects``, or a generated 40-rock set (made once)."""
    from stackplan.geometry.rocks import SceneParams

    if args.objects is not None:
        return args.objects
    return generated_set(args, f"rocks{SCENE_COUNT}", SceneParams(count=SCENE_COUNT), SCENE_SEED)


def flat_set(args: argparse.Namespace) -> Path:
    """The flat-stones folder: ``--flat-objects``, or 20 generated slabs (made once)."""
    from stackplan.geometry.rocks import SceneParams

    if args.flat_objects is not None:
        return args.flat_objects
    params = SceneParams(count=FLAT_COUNT, ground=True, kinds="slab")
    return generated_set(args, f"slabs{FLAT_COUNT}", params, FLAT_SEED)


def sweep(
    name: str,
    objects: Path,
    planners: tuple[PlannerEntry, ...],
    *,
    n_objects: int,
    repeats: int,
    args: argparse.Namespace,
) -> list[RunRecord]:
    config = SweepConfig(
        name=name,
        objects=str(objects),
        planners=planners,
        n_objects=n_objects,
        repeats=repeats,
        base_seed=0,
        verify={"noise_mm": 2.0, "noise_deg": 2.0, "trials": args.trials},
    )
    results = args.work / f"{name}.jsonl"
    if args.carry_over is not None and results.is_file():
        labels = carry_over_labels(args)
        rerun = {item.split(":")[-1] for item in labels if item.startswith(f"{name}:")}
        rerun |= {item for item in labels if ":" not in item}
        carry_over(config, results, rerun)
    began = time.perf_counter()
    summary = run_sweep(
        config,
        results_path=results,
        executor=make_executor("pool", workers=args.workers),
        keep_going=True,
    )
    log.info("%s: %s in %.0f s", name, summary, time.perf_counter() - began)
    labels = {entry.label for entry in planners}
    # a results file can hold runs of planners no longer in the sweep: report this sweep's
    records = [r for r in read_results(results) if r.repeat < repeats and r.planner in labels]
    write_report(records, args.out / name, formats=("png",), title=name, sources=[results])
    return records


def summary_rows(records: list[RunRecord], sweep_name: str) -> list[dict[str, Any]]:
    rows = []
    for label in dict.fromkeys(r.planner for r in records):
        runs = [r for r in records if r.planner == label]
        counts = [r.count for r in runs]
        standing = [int(r.extra.get("standing_count", r.count if r.stands else 0)) for r in runs]
        rates = [r.standing_rate for r in runs if r.standing_rate is not None]
        rows.append(
            {
                "sweep": sweep_name,
                "planner": label,
                "objects": runs[0].cell.get("n_objects", len(runs[0].objects)),
                "runs": len(runs),
                "median": statistics.median(counts),
                "mean": statistics.fmean(counts),
                "standing_median": statistics.median(standing),
                "stands": sum(r.stands for r in runs) / len(runs),
                "noisy": statistics.fmean(rates) if rates else float("nan"),
                "noisy90": sum(rate >= 0.9 for rate in rates) / len(rates) if rates else 0.0,
                "wall": statistics.fmean(r.planning_seconds for r in runs),
                "cpu": statistics.fmean(r.cpu_seconds for r in runs if r.cpu_seconds is not None),
            }
        )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    header = (
        "| sweep | planner | objects | runs | median count | mean count "
        "| median count standing in verify | stands (no noise) "
        "| standing rate, 2 mm / 2 deg (mean) | plans >= 90 % under noise "
        "| planning wall s (mean) | run CPU s (mean) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['sweep']} | {r['planner']} | {r['objects']} | {r['runs']} | {r['median']:g} "
        f"| {r['mean']:.2f} | {r['standing_median']:g} | {100 * r['stands']:.0f} % "
        f"| {100 * r['noisy']:.0f} % "
        f"| {100 * r['noisy90']:.0f} % | {r['wall']:.1f} | {r['cpu']:.1f} |"
        for r in rows
    ]
    return header + "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=Path, default=None, help="objects folder to use")
    parser.add_argument("--work", type=Path, default=Path("results/planners_bench"))
    parser.add_argument("--out", type=Path, default=Path("docs/planners"))
    parser.add_argument("--sets10", type=int, default=10, help="subsets of 10 rocks (0: none)")
    parser.add_argument("--sets25", type=int, default=3, help="subsets of 25 rocks (0: none)")
    parser.add_argument(
        "--ablation",
        choices=("verified", "stable"),
        default=None,
        help="also run the ablation of this planner",
    )
    parser.add_argument("--ablation-sets", type=int, default=5)
    parser.add_argument("--flat-sets", type=int, default=0, help="subsets of 10 slabs (0: none)")
    parser.add_argument(
        "--flat-objects", type=Path, default=None, help="slabs folder to use (else generated)"
    )
    parser.add_argument("--trials", type=int, default=10, help="noisy verification builds")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--carry-over",
        metavar="LABELS",
        default=None,
        help="comma-separated planner labels to re-run (LABEL in every sweep, SWEEP:LABEL in "
        "one); every other recorded run with its task's parameters, seed and objects is kept, "
        "given the present fingerprint",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", stream=sys.stderr)
    try:
        return bench(args)
    except StackplanError as exc:
        parser.exit(2, f"planners_bench: error: {exc}\n")


SWEEPS = ("planners10", "planners25", "ablation", "flat10")


def carry_over_labels(args: argparse.Namespace) -> list[str]:
    """``--carry-over``'s items (``LABEL`` or ``SWEEP:LABEL``), each checked against the
    sweeps and planner labels of this benchmark."""
    labels = [item.strip() for item in args.carry_over.split(",") if item.strip()]
    known = {entry.label for entry in (*MAIN, *FLAT)}
    if args.ablation:
        known |= {entry.label for entry in ablation_rungs(args.ablation)}
    for item in labels:
        sweep_name, _, label = item.rpartition(":")
        if sweep_name and sweep_name not in SWEEPS:
            raise StackplanError(
                f"--carry-over: unknown sweep {sweep_name!r} in {item!r} (sweeps: "
                + ", ".join(SWEEPS)
                + ")"
            )
        if label not in known:
            raise StackplanError(f"--carry-over: no planner is labelled {label!r} in {item!r}")
    return labels


def carry_over(config: SweepConfig, results: Path, rerun: set[str]) -> None:
    """Keep the recorded runs of ``results`` that a code change leaves as they were.

    A run's fingerprint covers every planner default, so a new planner parameter changes the
    fingerprint of every run of that planner, and resuming the sweep refuses them. For a
    change that only the planners labelled ``rerun`` feel (the user's claim; re-plan a few of
    the others with ``replan.py`` and read its ``same steps as recorded`` column to check
    it), the runs of every other planner whose recorded parameters, seed and objects are
    still their task's are given the present fingerprint, and the rest are dropped, so the
    sweep runs them again. The results file is rewritten atomically.
    """
    from stackplan.experiments.runner import plan_runs, resolve_objects

    tasks = {task.run_key: task for task in plan_runs(config, resolve_objects(config))}
    kept, dropped = [], 0
    for record in read_results(results):
        task = tasks.get(record.run_key)
        if (
            task is None
            or record.planner in rerun
            or dict(record.parameters) != task.parameters
            or record.seed != task.seed
            or tuple(record.objects) != tuple(task.object_ids)
        ):
            dropped += 1
            continue
        kept.append(dataclasses.replace(record, fingerprint=task.fingerprint))
    atomic_write_text(results, "".join(record.to_line() for record in kept))
    log.info("%s: %d runs carried over, %d to run again", results, len(kept), dropped)


def bench(args: argparse.Namespace) -> int:
    """Run the sweeps ``args`` asks for, print the table and write it with the reports."""
    from stackplan.assets import load_object_set

    began = time.perf_counter()
    if args.carry_over is not None:
        carry_over_labels(args)  # a bad label fails here, before any sweep
    rocks = args.sets10 or args.sets25 or args.ablation
    objects = objects_set(args) if rocks else None
    flat = flat_set(args) if args.flat_sets else None
    for root in (objects, flat):
        if root is not None:
            load_object_set(root)  # a bad folder fails here, not after an hour of sweeps
    rows = []
    if args.sets10:
        rows += summary_rows(
            sweep("planners10", objects, MAIN, n_objects=10, repeats=args.sets10, args=args),
            "planners10",
        )
    if args.sets25:
        rows += summary_rows(
            sweep("planners25", objects, MAIN, n_objects=25, repeats=args.sets25, args=args),
            "planners25",
        )
    if args.ablation:
        rows += summary_rows(
            sweep(
                "ablation",
                objects,
                ablation_rungs(args.ablation),
                n_objects=10,
                repeats=args.ablation_sets,
                args=args,
            ),
            "ablation",
        )
    if flat is not None:
        rows += summary_rows(
            sweep("flat10", flat, FLAT, n_objects=10, repeats=args.flat_sets, args=args),
            "flat10",
        )
    elapsed = time.perf_counter() - began
    text = table(rows)
    print(text)
    command = " ".join(["python", "benchmarks/planners_bench.py", *sys.argv[1:]])
    used = []
    if objects is not None:
        used.append(
            f"`{objects}` ({SCENE_COUNT} generated rocks, scene seed {SCENE_SEED} unless "
            "`--objects` was given)"
        )
    if flat is not None:
        used.append(
            f"flat10 `{flat}` ({FLAT_COUNT} generated slabs, scene seed {FLAT_SEED} unless "
            "`--flat-objects` was given)"
        )
    atomic_write_text(
        args.out / "bench.md",
        "# Planner benchmark\n\n"
        f"Command: `{command}`  \n"
        f"Objects: {'; '.join(used)}; verification noise 2 mm / 2 degrees, "
        f"{args.trials} noisy builds per plan.  \n"
        f"Machine: {platform.machine()}, Python {platform.python_version()}, stackplan "
        f"{__version__}; this run took {elapsed / 60:.1f} min (including resumed work).  \n"
        "Libraries: "
        + ", ".join(f"{name} {found}" for name, found in library_versions().items())
        + ".\n\n"
        + text,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
