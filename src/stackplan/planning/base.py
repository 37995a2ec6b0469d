"""The small planner interface every search strategy implements, and the data it returns.

A planner takes object definitions and an explicit random generator and returns a
:class:`PlanResult`: the placements, a trace of per-layer records and a :class:`Status` saying
why the search ended. Progress goes through a callback, never through prints.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.pose import Pose


class Status(enum.Enum):
    """Why a search stopped."""

    ALL_PLACED = "all_placed"  # every object is in the tower
    NO_VALID_CANDIDATE = "no_valid_candidate"  # no candidate of any remaining object was valid
    LIMIT_REACHED = "limit_reached"  # a layer, time or evaluation limit stopped the search


@dataclass(frozen=True)
class Placement:
    """One object placed in the tower: its target pose and the scores that chose it.

    Attributes
    ----------
    object_id : str
    pose : Pose
        Target pose of the object frame (centre of mass), world frame.
    cost : float
        The planner's cost of this placement (lower is better).
    support_area_m2 : float
        Area of the polygon of support under the object.
    kinetic_energy_j : float
        Kinetic energy after settling.
    extra : dict
        Planner-specific scores (for example stability margins), JSON-serialisable.
    """

    object_id: str
    pose: Pose
    cost: float
    support_area_m2: float
    kinetic_energy_j: float
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LayerRecord:
    """Trace of one layer of the search."""

    layer: int
    candidates: int
    valid: int
    best_cost: float | None
    chosen: str | None
    seconds: float
    extra: Mapping[str, Any] = field(default_factory=dict)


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
    """A search strategy: ``plan(objects, rng=...)`` returns a :class:`PlanResult`."""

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
    ) -> PlanResult: ...
