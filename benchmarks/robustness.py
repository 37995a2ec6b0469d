"""How robust saved plans are under placement noise, judged by more builds than a benchmark's.

    python benchmarks/robustness.py PLAN_OR_FOLDER [PLAN_OR_FOLDER ...] [--trials 40]
        [--noise-mm 2] [--noise-deg 2] [--seed 7] [--workers 2]

Each plan file (a folder is searched for them: the benchmark's ``WORK/flat10.plans/verified``,
say) is verified as ``stackplan verify PLAN --noise-mm 2 --noise-deg 2 --trials 40 --seed 7``
verifies it, the same builds with the same errors, and one Markdown table is printed: per plan
the objects, whether the nominal build stands and in how many of the noisy builds the tower
stands; then the mean standing rate and how many plans stand in at least 90 %. Ten builds per
plan (the benchmark's) decide "at least 90 %" with a wide margin of chance; the 40-build
figures of docs/planners.md ("Flat stones") come from this script.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from stackplan.errors import StackplanError
from stackplan.planning.planfile import load_plan, load_plan_objects
from stackplan.verify import VerifyParams, verify_plan
from top_tilts import plan_files

ROBUST = 0.9


def judge(path: Path, params: VerifyParams, seed: int) -> tuple[int, bool, int]:
    """``path``'s plan: its object count, whether it stands nominally, and in how many of
    ``params.trials`` noisy builds it stands (as ``stackplan verify --seed seed``)."""
    plan = load_plan(path)
    _, objects = load_plan_objects(plan, None, source=str(path))
    report = verify_plan(plan, objects, params, rng=seed, source=str(path))
    standing = sum(trial.stands for trial in report.trials)
    return report.count, report.stands, standing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+", type=Path, help="plan files or folders of them")
    parser.add_argument("--trials", type=int, default=40, help="noisy builds per plan")
    parser.add_argument("--noise-mm", type=float, default=2.0, help="std of the x, y error")
    parser.add_argument("--noise-deg", type=float, default=2.0, help="std of the rotation error")
    parser.add_argument("--seed", type=int, default=7, help="seed of the placement errors")
    parser.add_argument("--workers", type=int, default=2, help="plans verified at a time")
    args = parser.parse_args()
    try:
        if args.trials < 1 or args.workers < 1 or args.seed < 0:
            raise StackplanError("--trials and --workers must be >= 1, --seed >= 0")
        params = VerifyParams(noise_mm=args.noise_mm, noise_deg=args.noise_deg, trials=args.trials)
        paths = plan_files(args.plans)
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = [pool.submit(judge, path, params, args.seed) for path in paths]
            results = [future.result() for future in futures]
    except StackplanError as exc:
        parser.exit(2, f"robustness: error: {exc}\n")
    print(f"| plan | objects | stands (no noise) | standing in {args.trials} noisy builds |")
    print("|---|---|---|---|")
    rates = []
    for path, (count, stands, standing) in zip(paths, results, strict=True):
        rates.append(standing / args.trials)
        print(f"| {path} | {count} | {'yes' if stands else 'no'} | {standing} |")
    robust = sum(rate >= ROBUST for rate in rates)
    print(
        f"\n{len(rates)} plans, {args.noise_mm:g} mm / {args.noise_deg:g} deg, seed {args.seed}: "
        f"mean standing rate {sum(rates) / len(rates):.3f}; "
        f"{robust} of {len(rates)} stand in >= {ROBUST:.0%} of the builds"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
