"""The shared parameter checks: type and range together, one line naming field and value."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stackplan import paramcheck
from stackplan.errors import ParameterError
from stackplan.planning.registry import make_planner, planner_names


@dataclasses.dataclass(frozen=True)
class Knobs:
    count: int = 2
    scale: float = 0.5
    on: bool = True
    mode: str = "fast"
    limit: int | None = None
    shape: tuple[int, ...] = (1, 2)  # not a simple type: typed() leaves it alone


def test_integers_take_integers_in_range_only():
    paramcheck.integers(Knobs(count=np.int64(3)), ("count",), minimum=1)  # numpy integers pass
    for bad in (0, 1.5, True, "3", None):
        with pytest.raises(ParameterError, match=rf"^count must be an integer >= 1, got {bad!r}$"):
            paramcheck.integers(Knobs(count=bad), ("count",), minimum=1)
    paramcheck.integers(Knobs(), ("limit",), minimum=1, optional=True)
    with pytest.raises(ParameterError, match="limit must be None or an integer >= 1, got 0"):
        paramcheck.integers(Knobs(limit=0), ("limit",), minimum=1, optional=True)


def test_numbers_are_finite_and_the_message_gives_the_range():
    paramcheck.numbers(Knobs(scale=3), ("scale",))  # an integer is a number
    cases = [
        ({}, -0.5, "a number >= 0"),
        ({"strict": True}, 0.0, "a positive number"),
        ({"maximum": 1.0}, 1.5, r"a number in \[0, 1\]"),
        ({"maximum": 1.0, "strict": True}, 0.0, r"a number in \(0, 1\]"),
        ({"maximum": 30.0, "strict_maximum": True}, 30.0, r"a number in \[0, 30\)"),
        ({"minimum": 2.0, "strict": True}, 2.0, "a number > 2"),
        ({}, float("nan"), "a number >= 0"),
        ({}, float("inf"), "a number >= 0"),
        ({}, True, "a number >= 0"),
        ({}, "abc", "a number >= 0"),
    ]
    for options, value, wanted in cases:
        with pytest.raises(ParameterError, match=rf"^scale must be {wanted}, got "):
            paramcheck.numbers(Knobs(scale=value), ("scale",), **options)
    paramcheck.numbers(Knobs(scale=None), ("scale",), optional=True)
    with pytest.raises(ParameterError, match=r"^scale must be None or a number >= 0, got -1$"):
        paramcheck.numbers(Knobs(scale=-1), ("scale",), optional=True)
    with pytest.raises(ParameterError, match=r"^scale must be a number >= 0, got None$"):
        paramcheck.numbers(Knobs(scale=None), ("scale",))


def test_choices_flags_and_prefix():
    paramcheck.one_of(Knobs(), "mode", ("fast", "slow"))
    listed = "'fast', 'slow' or 'exact'"
    with pytest.raises(ParameterError, match=rf"^mode must be {listed}, got 'quick'$"):
        paramcheck.one_of(Knobs(mode="quick"), "mode", ("fast", "slow", "exact"))
    with pytest.raises(ParameterError, match=r"^on must be true or false, got 'yes'$"):
        paramcheck.flags(Knobs(on="yes"), ("on",))
    paramcheck.flags(Knobs(on=None), ("on",), optional=True)
    with pytest.raises(ParameterError, match=r"^on must be true, false or None, got 1$"):
        paramcheck.flags(Knobs(on=1), ("on",), optional=True)
    with pytest.raises(ParameterError, match=r"^noise\.count must be an integer >= 0, got -1$"):
        paramcheck.integers(Knobs(count=-1), ("count",), prefix="noise.")


def test_typed_checks_every_simple_field_by_its_annotation():
    paramcheck.typed(Knobs())
    paramcheck.typed(Knobs(scale=1, limit=4, shape="anything"))
    for changes, message in [
        ({"count": 2.0}, "count must be an integer, got 2.0"),
        ({"scale": "0.5"}, "scale must be a number, got '0.5'"),
        ({"on": 0}, "on must be true or false, got 0"),
        ({"mode": 3}, "mode must be text, got 3"),
        ({"limit": "4"}, "limit must be None or an integer, got '4'"),
    ]:
        with pytest.raises(ParameterError, match=f"^{message}$"):
            paramcheck.typed(Knobs(**changes))


@pytest.mark.parametrize("name", planner_names())
def test_every_planner_refuses_text_and_fractions_for_its_numbers(name):
    """Every planner's every numeric parameter refuses text, and every integer one 1.5, with
    an error that names it (they come from --param and experiment files as anything)."""
    parameters = make_planner(name, {}).parameters()
    flat = {
        (f"{group}.{key}" if isinstance(values, dict) else group): value
        for group, values in parameters.items()
        for key, value in (values.items() if isinstance(values, dict) else [(None, values)])
    }
    checked = 0
    for key, value in flat.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        bad = ["abc"] + ([1.5] if isinstance(value, int) else [])
        for wrong in bad:
            with pytest.raises(ParameterError, match=rf"{key.split('.')[-1]} must be .*got "):
                make_planner(name, {key: wrong})
        checked += 1
    assert checked >= 5
