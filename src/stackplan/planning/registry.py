"""Planner names -> factories, so the CLI and experiments select planners by name."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from stackplan.errors import ParameterError
from stackplan.physics.world import SimParams
from stackplan.planning.base import Planner

PlannerFactory = Callable[..., Planner]
_FACTORIES: dict[str, PlannerFactory] = {}

#: The planner used when none is named (``stackplan plan``, ``demo``, ``experiment``).
DEFAULT_PLANNER = "verified"


def register_planner(name: str, factory: PlannerFactory) -> None:
    """Register ``factory(*, simulation=None, **parameters) -> Planner`` under ``name``.

    Every factory takes the keyword ``simulation`` (a
    :class:`~stackplan.physics.world.SimParams` or None for the defaults) besides its own
    parameters; unknown parameter names must raise ``TypeError`` or ``ParameterError``.
    """
    _FACTORIES[name] = factory


def _load_builtin() -> None:
    # importing the planner modules registers them
    import stackplan.planning.beam
    import stackplan.planning.paper
    import stackplan.planning.verified  # noqa: F401


def planner_names() -> tuple[str, ...]:
    _load_builtin()
    return tuple(sorted(_FACTORIES))


def make_planner(
    name: str,
    parameters: Mapping[str, Any] | None = None,
    *,
    simulation: SimParams | None = None,
) -> Planner:
    """Build the planner ``name`` with ``parameters`` (unknown names and keys are errors)."""
    _load_builtin()
    if name not in _FACTORIES:
        known = ", ".join(sorted(_FACTORIES))
        raise ParameterError(f"unknown planner {name!r} (known: {known})")
    try:
        return _FACTORIES[name](simulation=simulation, **dict(parameters or {}))
    except TypeError as exc:
        raise ParameterError(f"planner {name!r}: {exc}") from None
