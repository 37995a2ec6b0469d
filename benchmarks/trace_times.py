"""Where a ``verified`` plan's time went and where its search ended, read from plan files.

    python benchmarks/trace_times.py PLAN_OR_FOLDER [PLAN_OR_FOLDER ...]

Per plan: the seconds spent evaluating candidates (``extra.evaluate_seconds`` of every layer
record) and checking towers (the rest of each record's ``seconds``), what the search reached
and what the confirmation kept (``extra.confirmation``), and every layer record at which no
evaluated candidate was valid, with its outcomes. Over all plans: the median and largest time
per tower check at each layer (a record's check time over its ``extra.checked``). The
figures of docs/planners.md on check times and dead layers come from this script.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from stackplan.errors import StackplanError
from stackplan.planning.planfile import load_plan
from top_tilts import plan_files, print_layer_table


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+", type=Path, help="plan files or folders of them")
    args = parser.parse_args()
    per_check: dict[int, list[float]] = defaultdict(list)
    try:
        paths = plan_files(args.plans)
        for path in paths:
            plan = load_plan(path)
            if plan.planner != "verified":
                raise StackplanError(f"{path}: a {plan.planner!r} plan, not a verified one")
            evaluate = check = 0.0
            dead = []
            for record in plan.trace:
                extra = record.extra or {}
                spent = float(extra.get("evaluate_seconds", 0.0))
                checked = int(extra.get("checked", 0))
                evaluate += spent
                check += record.seconds - spent
                if checked:
                    per_check[record.layer].append((record.seconds - spent) / checked)
                if record.candidates and not record.valid:
                    dead.append(f"layer {record.layer}: {extra.get('outcomes')}")
            confirmation = plan.extra.get("confirmation") or {}
            print(
                f"{path}: {plan.count} placed (search reached {confirmation.get('searched')}); "
                f"evaluating {evaluate:.1f} s, checking {check:.1f} s"
            )
            for line in dead:
                print(f"    no ranked candidate (valid, finite cost) at {line}")
    except StackplanError as exc:
        parser.exit(2, f"trace_times: error: {exc}\n")
    print_layer_table(per_check, "checks", "s per check")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
