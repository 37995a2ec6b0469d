"""Helpers shared by subcommands: flags generated from frozen parameter dataclasses."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, Literal, get_args, get_origin

from stackplan.errors import ParameterError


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
        elif kind in (int, float, str):
            parser.add_argument(flag, dest=dest, type=kind, default=None, help=help_text)
        elif isinstance(kind, types.UnionType) or get_origin(kind) is typing.Union:
            inner = [a for a in get_args(kind) if a is not type(None)]
            if len(inner) == 1 and inner[0] in (int, float, str):
                parser.add_argument(flag, dest=dest, type=inner[0], default=None, help=help_text)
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
