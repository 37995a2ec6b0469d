"""Entry point of the ``stackplan`` command.

Each subcommand lives in its own module of this package and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` to a callable taking
the parsed namespace and returning an exit code. User errors raise
:class:`stackplan.errors.StackplanError`; they are printed as one line, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from stackplan import __version__
from stackplan.errors import StackplanError

#: Subcommand modules, in the order ``stackplan --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "rocks",
    "preprocess",
    "plan",
    "replan",
    "verify",
    "execute",
    "render",
    "export",
    "demo",
    "experiment",
    "report",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stackplan",
        description="Plan target poses for stacking irregular rigid objects into tall towers.",
    )
    parser.add_argument("--version", action="version", version=f"stackplan {__version__}")
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more log output (-vv: debug, pybullet's banner included)",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"stackplan.cli.{name}").register(subparsers)
    return parser


def verbosity(argv: Sequence[str] | None) -> int:
    """How many ``-v`` come before the subcommand. Read before the subcommands are imported,
    so what their imports log (pybullet's banner, at debug level) follows ``-v`` too."""
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False, exit_on_error=False)
    pre.add_argument("-v", "--verbose", action="count", default=0)
    pre.add_argument("rest", nargs=argparse.REMAINDER)
    try:
        known, _ = pre.parse_known_args(sys.argv[1:] if argv is None else list(argv))
    except argparse.ArgumentError:  # the full parser reports it
        return 0
    return known.verbose


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(
        level=logging.WARNING - 10 * min(verbosity(argv), 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except StackplanError as exc:
        print(f"stackplan: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("stackplan: interrupted; finished outputs are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
