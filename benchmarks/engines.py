"""Do plans that stand in pybullet also stand in MuJoCo? The judge in both engines, side by side.

    python benchmarks/engines.py PLAN [PLAN ...] [--objects DIR] [--trials 10]
        [--noise-mm 2] [--noise-deg 2] [--seed 0] [--mujoco KEY=VALUE ...]

Each plan is verified as ``stackplan verify`` does (:func:`stackplan.verify.verify_plan`: every
object dynamic, placed one at a time, settle, hold; the same failure rules), once in pybullet
and once in MuJoCo (``engine="mujoco"``: the exported MJCF scene), nominally and in
``--trials`` noisy builds at ``--noise-mm`` / ``--noise-deg`` from the same seed, so both
engines see the same placement errors. ``--mujoco`` overrides a field of
:class:`stackplan.export.mjcf.MujocoParams` (``--mujoco cone=pyramidal --mujoco
solref_timeconst_s=0.02``) to see what a setting changes.

Prints one markdown row per plan (objects placed; nominal verdict and standing rate in each
engine) and the agreement: the share of plans standing in pybullet that also stand in MuJoCo
(nominal build), and the mean standing rates. A plan whose objects changed since it was made,
or that no longer loads, is listed as skipped with the reason.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import typing
from pathlib import Path
from typing import Any

from stackplan.errors import StackplanError
from stackplan.export.mjcf import MujocoParams
from stackplan.physics.build import BuildParams
from stackplan.planfile import load_plan, load_plan_objects
from stackplan.verify import VerifyReport, verify_plan


def mujoco_params(overrides: list[str]) -> MujocoParams:
    """MujocoParams with ``KEY=VALUE`` overrides, each value of its field's type."""
    hints = typing.get_type_hints(MujocoParams)
    values: dict[str, Any] = {}
    for item in overrides:
        key, _, text = item.partition("=")
        if key not in hints:
            raise SystemExit(f"--mujoco {item}: no such setting; one of {', '.join(hints)}")
        kind = hints[key]
        if kind is bool:
            values[key] = text.lower() in ("1", "true", "yes", "on")
        elif kind in (int, float):
            values[key] = kind(text)
        else:
            values[key] = text
    return MujocoParams(**values)


def verdict(report: VerifyReport | None) -> str:
    if report is None:
        return "-"
    rate = "-" if report.standing_rate is None else f"{report.standing_rate:.2f}"
    failed = "" if report.stands else f" ({report.failures[0].failure})"
    return f"{'yes' if report.stands else 'no'}{failed} / {rate}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("plans", type=Path, nargs="+", help="plan files")
    parser.add_argument(
        "--objects", type=Path, default=None, help="objects set (default: each plan's)"
    )
    parser.add_argument("--trials", type=int, default=10, help="noisy builds per plan and engine")
    parser.add_argument("--noise-mm", type=float, default=2.0)
    parser.add_argument("--noise-deg", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=0, help="seed of the placement errors")
    parser.add_argument(
        "--mujoco-only", action="store_true", help="skip pybullet (to compare MuJoCo settings)"
    )
    parser.add_argument(
        "--mujoco", action="append", default=[], metavar="KEY=VALUE", help="a MuJoCo setting"
    )
    args = parser.parse_args()
    chosen = mujoco_params(args.mujoco)
    params = BuildParams(noise_mm=args.noise_mm, noise_deg=args.noise_deg, trials=args.trials)
    changed = {
        f.name: getattr(chosen, f.name)
        for f in dataclasses.fields(MujocoParams)
        if getattr(chosen, f.name) != f.default
    }
    print(
        f"noise {args.noise_mm:g} mm / {args.noise_deg:g} deg, {args.trials} trials, seed "
        f"{args.seed}; MuJoCo settings: {changed or 'defaults'}\n"
    )
    print(
        "| plan | count | pybullet stands / rate | mujoco stands / rate | s pybullet | s mujoco |"
    )
    print("|---|---:|---|---|---:|---:|")
    rows = []
    for path in args.plans:
        name = "/".join(part for part in path.parts[-4:] if part != "/")
        try:
            plan = load_plan(path)
            _, objects = load_plan_objects(plan, args.objects, source=str(path))
        except StackplanError as exc:
            print(f"| {name} | skipped: {exc} | | | | |")
            continue
        reports = {}
        seconds = {}
        for engine in ("mujoco",) if args.mujoco_only else ("pybullet", "mujoco"):
            started = time.perf_counter()
            reports[engine] = verify_plan(
                plan, objects, params, rng=args.seed, engine=engine, mujoco_params=chosen
            )
            seconds[engine] = time.perf_counter() - started
        print(
            f"| {name} | {plan.count} | {verdict(reports.get('pybullet'))} | "
            f"{verdict(reports['mujoco'])} | {seconds.get('pybullet', 0.0):.1f} | "
            f"{seconds['mujoco']:.1f} |",
            flush=True,
        )
        rows.append(reports)
    if args.mujoco_only:
        stand = sum(r["mujoco"].stands for r in rows)
        mj = sum(r["mujoco"].standing_rate or 0.0 for r in rows) / max(1, len(rows))
        print(f"\n{stand}/{len(rows)} stand in MuJoCo; mean standing rate under noise {mj:.2f}")
        return
    standing = [r for r in rows if r["pybullet"].stands]
    both = sum(r["mujoco"].stands for r in standing)
    print()
    if standing:
        print(
            f"agreement: {both}/{len(standing)} plans standing in pybullet also stand in MuJoCo "
            f"({both / len(standing):.0%}); "
            f"{sum(r['mujoco'].stands for r in rows)}/{len(rows)} stand in MuJoCo in all"
        )
    pairs = [
        (a.stands, b.stands)
        for r in rows
        for a, b in zip(r["pybullet"].trials, r["mujoco"].trials, strict=True)
    ]
    if pairs:
        same = sum(a == b for a, b in pairs)
        only_pb = sum(a and not b for a, b in pairs)
        only_mj = sum(b and not a for a, b in pairs)
        print(
            f"noisy builds (the same placement errors in both engines): {same}/{len(pairs)} "
            f"get the same verdict ({same / len(pairs):.0%}); {only_pb} stand only in "
            f"pybullet, {only_mj} only in MuJoCo"
        )
    if rows:
        pb = sum(r["pybullet"].standing_rate or 0.0 for r in rows) / len(rows)
        mj = sum(r["mujoco"].standing_rate or 0.0 for r in rows) / len(rows)
        print(f"mean standing rate under noise: pybullet {pb:.2f}, MuJoCo {mj:.2f}")


if __name__ == "__main__":
    main()
