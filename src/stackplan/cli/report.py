"""``stackplan report``: the table and plots of one or more sweeps' results files."""

from __future__ import annotations

import argparse
from pathlib import Path

from stackplan.cli.common import add_command
from stackplan.errors import ParameterError
from stackplan.experiments.report import FORMATS, load_records, write_report
from stackplan.text import plural


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "report",
        help="table and plots of experiment results (the paper's Fig. 3 / Fig. 4)",
        description=(
            "Print a table per cell and planner (mean, median, min, max tower count; share of "
            "towers that stand; mean planning time) and write the plots: the normalised density "
            "of tower counts and heights per cell, the raw counts, and planning time against "
            "count. Several results files are combined (for example two planners' sweeps)."
        ),
    )
    parser.add_argument("results", nargs="+", type=Path, help="results files (JSON lines)")
    parser.add_argument(
        "--out", type=Path, help="folder for the plots (default: <first results>_report/)"
    )
    parser.add_argument(
        "--formats",
        default=",".join(FORMATS),
        help=f"comma-separated plot formats (default: {','.join(FORMATS)})",
    )
    parser.add_argument("--title", help="title of the plots (default: the sweep names)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    formats = [f.strip().lower() for f in args.formats.split(",") if f.strip()]
    if not formats:
        raise ParameterError("--formats: give at least one of " + ", ".join(FORMATS))
    for fmt in formats:
        if fmt not in FORMATS:
            raise ParameterError(f"--formats: unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    records = load_records(args.results)
    first = args.results[0]
    out = args.out or first.with_name(f"{first.stem}_report")
    written = write_report(records, out, formats=formats, title=args.title, sources=args.results)
    print(written.table, end="")
    print(f"\n{plural(len(records), 'run')}; wrote {plural(len(written.files), 'file')} to {out}")
    return 0
