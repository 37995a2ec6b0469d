"""Helpers shared by subcommands: flags generated from frozen parameter dataclasses,
``KEY=VALUE`` parameters, the help layout and progress bars that draw only on a terminal."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from stackplan.errors import ParameterError


class HelpFormatter(argparse.HelpFormatter):
    """argparse's layout with the help texts in a wider left column, so most flags take one
    line of ``--help``, not two."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=28)


def add_command(
    subparsers: argparse._SubParsersAction, name: str, **kwargs: Any
) -> argparse.ArgumentParser:
    """A subcommand's parser, with the shared help layout."""
    return subparsers.add_parser(name, formatter_class=HelpFormatter, **kwargs)


def check_output_file(out: Path, *, overwrite: bool) -> None:
    """Refuse ``--out`` when it names a folder, or an existing file without ``--overwrite``."""
    if out.is_dir():
        raise ParameterError(f"{out}: is a folder; --out must name a file")
    if out.exists() and not overwrite:
        raise ParameterError(f"{out}: exists; pass --overwrite to replace it")


def parse_key_value(text: str, *, flag: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as (key, value): the value as JSON where it parses, else the string;
    dashes in the key become underscores. ``flag`` names the option in errors."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ParameterError(f"{flag} {text!r}: expected KEY=VALUE")
    try:
        parsed: Any = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key.strip().replace("-", "_"), parsed


def field_names(cls: type) -> list[str]:
    """The names of the fields of dataclass ``cls`` that take a plain value (not a nested
    parameter dataclass)."""
    return [
        f.name
        for f in dataclasses.fields(cls)
        if f.init and not dataclasses.is_dataclass(typing.get_type_hints(cls)[f.name])
    ]


def split_key_values(
    texts: Sequence[str], classes: Mapping[str, type], *, flag: str
) -> dict[str, dict[str, Any]]:
    """``KEY=VALUE`` texts sorted by the dataclass (named in ``classes``) that has the field
    KEY: ``{class name: {field: value}}``. A key no class has is an error naming the flag and
    the known keys."""
    owner = {name: label for label, cls in classes.items() for name in field_names(cls)}
    values: dict[str, dict[str, Any]] = {label: {} for label in classes}
    for text in texts:
        key, value = parse_key_value(text, flag=flag)
        if key not in owner:
            known = ", ".join(sorted(owner))
            raise ParameterError(f"{flag} {key}: no such parameter (known: {known})")
        values[owner[key]][key] = value
    return values


def add_mujoco_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--mujoco KEY=VALUE``: a MuJoCo setting (:class:`~stackplan.export.mjcf.MujocoParams`)."""
    from stackplan.export.mjcf import MujocoParams

    group = parser.add_argument_group(
        f"MuJoCo ({what})", "Keys: " + ", ".join(field_names(MujocoParams)) + "."
    )
    group.add_argument(
        "--mujoco",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a MuJoCo setting (docs/parameters.md); repeatable",
    )


def mujoco_parameters(args: argparse.Namespace):
    """The MuJoCo settings of ``--mujoco KEY=VALUE`` (defaults for the others)."""
    from stackplan.export.mjcf import MujocoParams

    values = split_key_values(args.mujoco, {"mujoco": MujocoParams}, flag="--mujoco")["mujoco"]
    return MujocoParams(**values)


def progress_bar(**kwargs: Any):
    """A tqdm bar on stderr that draws only when stderr is a terminal (never ``\\r`` frames
    into a log file) and is cleared when it closes. Open it at the first update, not before
    the work starts, so an error found first is printed alone."""
    from tqdm import tqdm

    options: dict[str, Any] = {
        "file": sys.stderr,
        "disable": None,  # tqdm: off unless the file is a terminal
        "leave": False,
        "dynamic_ncols": True,
    }
    return tqdm(**{**options, **kwargs})


class LazyBar:
    """A :func:`progress_bar` opened at its first :meth:`show`; a context manager."""

    def __init__(self, **kwargs: Any) -> None:
        self._kwargs = kwargs
        self._bar = None

    def show(self, done: int, total: int, postfix: str | None = None) -> None:
        """Draw ``done`` of ``total`` (and ``postfix`` after the counts)."""
        if self._bar is None:
            self._bar = progress_bar(total=total, **self._kwargs)
        bar = self._bar
        bar.total, bar.n = total, done
        if postfix:
            bar.set_postfix_str(postfix, refresh=False)
        bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> LazyBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: The placeholder ``--help`` shows for a flag's value, by the field's type.
_METAVARS: dict[type, str] = {int: "N", float: "X", str: "TEXT"}


def _flag(prefix: str, name: str) -> str:
    return "--" + (prefix + name).replace("_", "-")


def add_dataclass_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    prefix: str = "",
    exclude: Iterable[str] = (),
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Add one ``--flag`` per field of the frozen dataclass ``cls`` (defaults from the class).

    Field metadata ``help`` becomes the flag's help text. Supported field types: int, float,
    str, bool (``--flag/--no-flag``) and ``Literal[...]`` (choices). Every flag defaults to
    ``None`` so :func:`dataclass_from_args` keeps the dataclass's own defaults, or the
    command's own ``defaults`` (by field name; pass the same to :func:`dataclass_from_args`),
    which the help text then shows.
    """
    defaults = dict(defaults or {})
    hints = typing.get_type_hints(cls)
    skip = set(exclude)
    for field in dataclasses.fields(cls):
        if field.name in skip or not field.init:
            continue
        kind = hints[field.name]
        default = field.default if field.default is not dataclasses.MISSING else None
        default = defaults.get(field.name, default)
        help_text = field.metadata.get("help", "")
        help_text = f"{help_text} (default: {default})" if help_text else f"default: {default}"
        flag = _flag(prefix, field.name)
        dest = prefix.replace("-", "_") + field.name
        if kind is bool:
            parser.add_argument(
                flag, dest=dest, action=argparse.BooleanOptionalAction, default=None, help=help_text
            )
        elif get_origin(kind) is Literal:
            parser.add_argument(
                flag, dest=dest, choices=list(get_args(kind)), default=None, help=help_text
            )
        elif kind in _METAVARS:
            parser.add_argument(
                flag, dest=dest, type=kind, default=None, metavar=_METAVARS[kind], help=help_text
            )
        elif isinstance(kind, types.UnionType) or get_origin(kind) is typing.Union:
            inner = [a for a in get_args(kind) if a is not type(None)]
            if len(inner) == 1 and inner[0] in _METAVARS:
                parser.add_argument(
                    flag,
                    dest=dest,
                    type=inner[0],
                    default=None,
                    metavar=_METAVARS[inner[0]],
                    help=help_text,
                )
        # other field types (nested dataclasses, tuples) are not exposed as flags


def dataclass_from_args(
    cls: type,
    args: argparse.Namespace,
    *,
    prefix: str = "",
    defaults: Mapping[str, Any] | None = None,
    **overrides: Any,
):
    """Build ``cls`` from the flags :func:`add_dataclass_arguments` added (None keeps the
    ``defaults`` given, else the dataclass's own); ``overrides`` win over both."""
    values: dict[str, Any] = dict(defaults or {})
    for field in dataclasses.fields(cls):
        dest = prefix.replace("-", "_") + field.name
        value = getattr(args, dest, None)
        if value is not None:
            values[field.name] = value
    values.update(overrides)
    try:
        return cls(**values)
    except TypeError as exc:
        raise ParameterError(str(exc)) from None
