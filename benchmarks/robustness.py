"""How robust saved plans are under placement noise, judged by more builds than a benchmark's.

    python benchmarks/robustness.py PLAN_OR_FOLDER [PLAN_OR_FOLDER ...] [--trials 40]
        [--noise-mm 2] [--noise-deg 2] [--seed 7] [--workers 2] [--robust-count]

Each plan file (a folder is searched for them: a sweep's ``PLANS/contact`` folder, say) is
verified as ``stackplan verify PLAN --noise-mm 2 --noise-deg 2 --trials 40 --seed 7`` verifies
it, the same builds with the same errors, and one Markdown table is printed: per plan the
objects, whether the nominal build stands and in how many of the noisy builds the tower
stands; then the mean standing rate and how many plans stand in at least 90 %. Ten builds per
plan (a sweep's) decide "at least 90 %" with a wide margin of chance; 40 decide it closer.

With ``--robust-count`` each plan's bottom objects are judged too: the robust count is the
most objects of a plan, counted from the ground, whose tower stands nominally and in at least
90 % of the noisy builds (the plan's first k placements verified as a plan of their own, from
all of them down, with the same seed). It is what a plan is worth to a robot that must not
see its tower fall: a plan of 5 whose top two fall in a third of the builds counts 3 or
fewer. A plan whose single base object tips in more than 10 % of the builds counts 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from stackplan.errors import StackplanError
from stackplan.experiments.report import ROBUST_RATE
from stackplan.physics.build import BuildParams
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.verify import verify_plan


def plan_files(paths: list[Path]) -> list[Path]:
    """The plan files named, and those under the folders named (sorted)."""
    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            found += sorted(path.rglob("*.json"))
        elif path.is_file():
            found.append(path)
        else:
            raise StackplanError(f"{path}: no such plan file or folder")
    if not found:
        raise StackplanError(f"{', '.join(map(str, paths))}: no plan files")
    return found


def judge(
    path: Path, params: BuildParams, seed: int, robust_count: bool = False
) -> tuple[int, bool, int, int | None]:
    """``path``'s plan: its object count, whether it stands nominally, in how many of
    ``params.trials`` noisy builds it stands (as ``stackplan verify --seed seed``) and, with
    ``robust_count``, its robust count (else ``None``)."""
    plan = load_plan(path)
    _, objects = load_plan_objects(plan, None, source=str(path))
    report = verify_plan(plan, objects, params, rng=seed, source=str(path))
    standing = sum(trial.stands for trial in report.trials)
    robust: int | None = None
    if robust_count:
        robust = 0
        for count in range(plan.count, 0, -1):
            part = report
            if count < plan.count:
                bottom = dataclasses.replace(plan, placements=plan.placements[:count])
                part = verify_plan(bottom, objects[:count], params, rng=seed, source=str(path))
            if part.stands and sum(t.stands for t in part.trials) / params.trials >= ROBUST_RATE:
                robust = count
                break
    return report.count, report.stands, standing, robust


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+", type=Path, help="plan files or folders of them")
    parser.add_argument("--trials", type=int, default=40, help="noisy builds per plan")
    parser.add_argument("--noise-mm", type=float, default=2.0, help="std of the x, y error")
    parser.add_argument("--noise-deg", type=float, default=2.0, help="std of the rotation error")
    parser.add_argument("--seed", type=int, default=7, help="seed of the placement errors")
    parser.add_argument("--workers", type=int, default=2, help="plans verified at a time")
    parser.add_argument(
        "--robust-count",
        action="store_true",
        help="also the most bottom objects that stand in >= 90 %% of the builds",
    )
    args = parser.parse_args()
    try:
        if args.trials < 1 or args.workers < 1 or args.seed < 0:
            raise StackplanError("--trials and --workers must be >= 1, --seed >= 0")
        params = BuildParams(noise_mm=args.noise_mm, noise_deg=args.noise_deg, trials=args.trials)
        paths = plan_files(args.plans)
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = [
                pool.submit(judge, path, params, args.seed, args.robust_count) for path in paths
            ]
            results = [future.result() for future in futures]
    except StackplanError as exc:
        parser.exit(2, f"robustness: error: {exc}\n")
    extra = " robust count |" if args.robust_count else ""
    print(f"| plan | objects | stands (no noise) | standing in {args.trials} noisy builds |{extra}")
    print("|---|---|---|---|" + ("---|" if args.robust_count else ""))
    rates, robust_counts = [], []
    for path, (count, stands, standing, robust_count) in zip(paths, results, strict=True):
        rates.append(standing / args.trials)
        row = f"| {path} | {count} | {'yes' if stands else 'no'} | {standing} |"
        if robust_count is not None:
            robust_counts.append(robust_count)
            row += f" {robust_count} |"
        print(row)
    robust = sum(rate >= ROBUST_RATE for rate in rates)
    print(
        f"\n{len(rates)} plans, {args.noise_mm:g} mm / {args.noise_deg:g} deg, seed {args.seed}: "
        f"mean standing rate {sum(rates) / len(rates):.3f}; "
        f"{robust} of {len(rates)} stand in >= {ROBUST_RATE:.0%} of the builds"
    )
    if robust_counts:
        print(
            f"robust count: median {statistics.median(robust_counts):g}, "
            f"mean {statistics.mean(robust_counts):.2f} "
            f"({' '.join(map(str, robust_counts))})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
