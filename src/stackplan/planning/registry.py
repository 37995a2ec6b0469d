"""Planner names -> factories, so the CLI and experiments select planners by name.

:data:`PLANNERS` is a static table that names each factory as ``"module:attribute"``; the module
is imported only when that planner is made, as entry points are loaded. Listing the names
imports no planner, and no planner module imports this one.

A factory is called as ``factory(*, simulation=None, **parameters) -> Planner``: ``simulation``
is a :class:`~stackplan.physics.world.SimParams` (None for the defaults), and an unknown
parameter name must raise ``TypeError`` or :class:`~stackplan.errors.ParameterError`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from stackplan.errors import ParameterError
from stackplan.physics.world import SimParams
from stackplan.planning.base import Planner

PlannerFactory = Callable[..., Planner]

#: Planner name -> its factory, as ``"module:attribute"``.
PLANNERS: Mapping[str, str] = MappingProxyType(
    {
        "contact": "stackplan.planning.contact:make",
        "greedy": "stackplan.planning.paper:make",
    }
)

#: The planner used when none is named (``stackplan plan``, ``demo``, ``experiment``).
DEFAULT_PLANNER = "contact"


def planner_names() -> tuple[str, ...]:
    """The planner names, sorted."""
    return tuple(sorted(PLANNERS))


def _factory(name: str) -> PlannerFactory:
    if name not in PLANNERS:
        known = ", ".join(planner_names())
        raise ParameterError(f"unknown planner {name!r} (known: {known})")
    module, _, attribute = PLANNERS[name].partition(":")
    return getattr(importlib.import_module(module), attribute)


def make_planner(
    name: str,
    parameters: Mapping[str, Any] | None = None,
    *,
    simulation: SimParams | None = None,
) -> Planner:
    """Build the planner ``name`` with ``parameters`` (unknown names and keys are errors)."""
    factory = _factory(name)
    try:
        return factory(simulation=simulation, **dict(parameters or {}))
    except TypeError as exc:
        raise ParameterError(f"planner {name!r}: {exc}") from None
