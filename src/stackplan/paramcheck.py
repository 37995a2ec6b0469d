"""Checks of parameter values, shared by every parameter dataclass.

Parameters reach stackplan from Python, from the command line (``--param key=value``, whose
values are parsed as JSON or kept as text) and from experiment files (TOML), so a value can be
of any type. A parameter class checks its fields in ``__post_init__`` with these helpers; each
checks the type and the range together and raises :class:`~stackplan.errors.ParameterError`
with one line that names the field and the value (``n_samples must be an integer >= 1, got
1.5``). :func:`typed` then checks the type of every remaining ``int``, ``float``, ``bool`` or
``str`` field (``X | None`` also takes ``None``), so no value reaches the code that uses it as
the wrong type.

Integers are Python or numpy integers, never ``True`` or ``False``; numbers are integers or
finite floats; flags are ``True`` or ``False``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers as _numbers
import types
import typing
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from stackplan.errors import ParameterError

__all__ = ["flags", "integers", "is_integer", "is_number", "numbers", "one_of", "typed"]


def is_integer(value: object) -> bool:
    """A Python or numpy integer, not ``True`` or ``False``."""
    return isinstance(value, _numbers.Integral) and not isinstance(value, bool)


def is_number(value: object) -> bool:
    """An integer or a finite float (not ``True`` or ``False``)."""
    return (
        isinstance(value, _numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def integers(
    owner: object,
    names: Iterable[str],
    *,
    minimum: int = 0,
    optional: bool = False,
    prefix: str = "",
) -> None:
    """Each field of ``names`` is an integer >= ``minimum`` (or ``None`` when ``optional``)."""
    for name in names:
        value = getattr(owner, name)
        if optional and value is None:
            continue
        if not (is_integer(value) and value >= minimum):
            kind = "None or an integer" if optional else "an integer"
            raise ParameterError(f"{prefix}{name} must be {kind} >= {minimum}, got {value!r}")


def numbers(
    owner: object,
    names: Iterable[str],
    *,
    minimum: float = 0.0,
    maximum: float | None = None,
    strict: bool = False,
    strict_maximum: bool = False,
    optional: bool = False,
    prefix: str = "",
) -> None:
    """Each field of ``names`` is a finite number >= ``minimum`` (> with ``strict``) and, when
    ``maximum`` is given, <= ``maximum`` (< with ``strict_maximum``); or ``None`` when
    ``optional``."""
    for name in names:
        value = getattr(owner, name)
        if optional and value is None:
            continue
        ok = is_number(value)
        if ok:
            ok = value > minimum if strict else value >= minimum
        if ok and maximum is not None:
            ok = value < maximum if strict_maximum else value <= maximum
        if not ok:
            none = "None or " if optional else ""
            raise ParameterError(
                f"{prefix}{name} must be {none}"
                f"{_describe(minimum, maximum, strict, strict_maximum)}, got {value!r}"
            )


def _describe(minimum: float, maximum: float | None, strict: bool, strict_maximum: bool) -> str:
    if maximum is None:
        if minimum == -math.inf:
            return "a number"
        if strict and minimum == 0:
            return "a positive number"
        return f"a number {'>' if strict else '>='} {minimum:g}"
    low = "(" if strict else "["
    high = ")" if strict_maximum else "]"
    return f"a number in {low}{minimum:g}, {maximum:g}{high}"


def one_of(owner: object, name: str, choices: Sequence[str], *, prefix: str = "") -> None:
    """The field ``name`` is one of ``choices``."""
    value = getattr(owner, name)
    if not (isinstance(value, str) and value in choices):
        quoted = [repr(c) for c in choices]
        listed = quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
        raise ParameterError(f"{prefix}{name} must be {listed}, got {value!r}")


def flags(owner: object, names: Iterable[str], *, optional: bool = False, prefix: str = "") -> None:
    """Each field of ``names`` is ``True`` or ``False`` (or ``None`` when ``optional``)."""
    for name in names:
        value = getattr(owner, name)
        if optional and value is None:
            continue
        if not isinstance(value, bool):
            choices = "true, false or None" if optional else "true or false"
            raise ParameterError(f"{prefix}{name} must be {choices}, got {value!r}")


def typed(owner: object, *, prefix: str = "") -> None:
    """Every ``int``, ``float``, ``bool`` and ``str`` field of the dataclass ``owner`` holds a
    value of that type (``X | None`` also ``None``); fields of other types are not looked at."""
    for name, (kind, optional) in _simple_fields(type(owner)).items():
        value = getattr(owner, name)
        if optional and value is None:
            continue
        accepts, what = _TYPES[kind]
        if not accepts(value):
            none = "None or " if optional else ""
            raise ParameterError(f"{prefix}{name} must be {none}{what}, got {value!r}")


#: For each simple annotation: what a value must pass, and how the message calls it.
_TYPES: dict[type, tuple[Callable[[object], bool], str]] = {
    int: (is_integer, "an integer"),
    float: (is_number, "a number"),
    bool: (lambda value: isinstance(value, bool), "true or false"),
    str: (lambda value: isinstance(value, str), "text"),
}


@functools.cache
def _simple_fields(cls: type) -> dict[str, tuple[type, bool]]:
    """``{field: (int | float | bool | str, optional)}`` for the dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    out: dict[str, tuple[type, bool]] = {}
    for f in dataclasses.fields(cls):
        hint: Any = hints.get(f.name)
        optional = False
        if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
            args = [a for a in typing.get_args(hint) if a is not type(None)]
            optional = len(args) < len(typing.get_args(hint))
            if len(args) != 1:
                continue
            hint = args[0]
        if hint in (int, float, bool, str):
            out[f.name] = (hint, optional)
    return out
