"""The small planner interface every search strategy implements, and the data it returns.

A planner takes object definitions and an explicit random generator and returns a
:class:`PlanResult`: the placements, a trace of per-layer records and a
:class:`~stackplan.planfile.Status` saying why the search ended (those three are the plan
file's, :mod:`stackplan.planfile`). Progress goes through a callback, never through prints.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.observation import Observation
from stackplan.planfile import LayerRecord, Placement, Status


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns."""

    placements: tuple[Placement, ...]
    status: Status
    trace: tuple[LayerRecord, ...]
    planning_seconds: float
    extra: dict[str, Any] = field(default_factory=dict)  # the planner's own record, for the plan

    @property
    def count(self) -> int:
        return len(self.placements)


@dataclass(frozen=True)
class ProgressEvent:
    """Reported after each batch of candidates: layer, candidates tried, best cost so far."""

    layer: int
    candidates_tried: int
    candidates_total: int
    best_cost: float | None
    placed: int


ProgressCallback = Callable[[ProgressEvent], None]


@runtime_checkable
class Planner(Protocol):
    """A search strategy: ``plan(objects, rng=...)`` returns a :class:`PlanResult`.

    ``observed`` (objects of ``objects`` already placed, bottom first, at their observed
    poses) asks for the rest of the tower on top of them; a planner that cannot plan from an
    observed tower raises :class:`~stackplan.errors.ParameterError` when it is not empty.
    """

    name: str

    def parameters(self) -> dict[str, Any]:
        """All parameters, JSON-serialisable, as written into plan files."""
        ...

    def plan(
        self,
        objects: Sequence[ObjectDef],
        *,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
        observed: Sequence[Observation] = (),
    ) -> PlanResult: ...
