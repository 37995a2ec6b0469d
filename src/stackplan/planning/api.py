"""One call from an objects set to a complete :class:`~stackplan.planfile.Plan`.

:func:`run_planner` is what the CLI, the demo and the experiment runner call: it picks the
objects (all, given ids, or a random subset drawn with the seed), builds the named planner,
runs it with its own random stream and fills every field of the plan file.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from stackplan.assets.objectdef import ObjectDef, ObjectSet
from stackplan.errors import ParameterError
from stackplan.observation import Observation
from stackplan.paramcheck import is_integer
from stackplan.physics.world import SimParams
from stackplan.planfile import Plan
from stackplan.planning.base import PlanResult, ProgressCallback
from stackplan.planning.registry import DEFAULT_PLANNER, make_planner
from stackplan.planning.stack import tower_height_m

log = logging.getLogger(__name__)

#: BLAS threads a plan runs with. Its matrix products are small (3 x 3 rotations of 10^5
#: surface points): on 10 real stones a second thread took the same wall time and 40 % more
#: CPU, and planners running side by side in a sweep (one per core) oversubscribed the cores.
BLAS_THREADS = 1


def select_objects(
    object_set: ObjectSet,
    *,
    object_ids: Sequence[str] | None = None,
    n_objects: int | None = None,
    rng: np.random.Generator,
) -> tuple[ObjectDef, ...]:
    """The objects a run considers, in the order the planner visits them.

    With ``object_ids``: exactly those, in that order. With ``n_objects``: that many distinct
    objects drawn with ``rng``, in the order drawn. With neither: the whole set in manifest
    order.
    """
    if object_ids is not None and n_objects is not None:
        raise ParameterError("give either object_ids or n_objects, not both")
    if object_ids is not None:
        ids = [str(i) for i in object_ids]
        if not ids:
            raise ParameterError("object_ids is empty")
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ParameterError(f"object_ids repeats {', '.join(duplicates)}")
        return object_set.subset(ids)
    if n_objects is not None:
        if not is_integer(n_objects):
            raise ParameterError(f"n_objects must be an integer, got {n_objects!r}")
        if not 1 <= n_objects <= len(object_set):
            raise ParameterError(
                f"n_objects must be between 1 and {len(object_set)} (the objects in "
                f"{object_set.root}), got {n_objects}"
            )
        drawn = rng.choice(len(object_set), size=int(n_objects), replace=False)
        return tuple(object_set.objects[int(i)] for i in drawn)
    return tuple(object_set.objects)


def run_planner(
    object_set: ObjectSet,
    *,
    planner: str = DEFAULT_PLANNER,
    parameters: Mapping[str, Any] | None = None,
    seed: int = 0,
    object_ids: Sequence[str] | None = None,
    n_objects: int | None = None,
    simulation: SimParams | None = None,
    progress: ProgressCallback | None = None,
    observed: Sequence[Observation] = (),
) -> Plan:
    """Plan a tower from ``object_set`` and return the complete plan.

    Parameters
    ----------
    object_set : ObjectSet
    planner : str
        A registered planner name (:func:`~stackplan.planning.registry.planner_names`).
    parameters : mapping, optional
        The planner's parameters; those not given keep their defaults.
    seed : int
        The one seed of the run. ``numpy.random.default_rng(seed).spawn(2)`` gives two
        independent streams: one draws the subset (with ``n_objects``), the other is the
        planner's.
    object_ids, n_objects : optional
        Which objects to consider (see :func:`select_objects`); the whole set by default.
    simulation : SimParams, optional
    progress : callable, optional
        Receives the planner's :class:`~stackplan.planning.base.ProgressEvent` s.
    observed : sequence of Observation, optional
        Objects already placed (bottom first) at their observed world poses: the plan is the
        rest of the tower on top of them (``stackplan replan``). Each must be among the objects
        considered; the plan's first steps are theirs, marked ``extra["observed"]``. Only the
        ``contact`` planner plans from an observed tower.

    Returns
    -------
    Plan
        Same inputs and seed give identical placements.
    """
    if not is_integer(seed) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    simulation = simulation or SimParams()
    subset_rng, plan_rng = np.random.default_rng(int(seed)).spawn(2)
    objects = select_objects(object_set, object_ids=object_ids, n_objects=n_objects, rng=subset_rng)
    considered = {obj.id for obj in objects}
    outside = [o.object_id for o in observed if o.object_id not in considered]
    if outside:
        raise ParameterError(
            f"observed object(s) {', '.join(outside)} are not among the objects considered"
        )
    strategy = make_planner(planner, parameters, simulation=simulation)
    log.info("planning with %s over %d objects (seed %d)", planner, len(objects), seed)
    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        if observed:
            result: PlanResult = strategy.plan(
                objects, rng=plan_rng, progress=progress, observed=observed
            )
        else:
            result = strategy.plan(objects, rng=plan_rng, progress=progress)
    by_id = {obj.id: obj for obj in objects}
    placed = [by_id[p.object_id] for p in result.placements]
    height = tower_height_m(placed, [p.pose for p in result.placements])
    return Plan(
        placements=result.placements,
        planner=strategy.name,
        parameters=strategy.parameters(),
        simulation=dataclasses.asdict(simulation),
        seed=int(seed),
        status=result.status,
        objects_root=str(object_set.root.resolve()),
        manifest_sha256=object_set.manifest_sha256,
        object_hashes={obj.id: obj.sha256 for obj in objects},
        height_m=height,
        planning_seconds=result.planning_seconds,
        trace=result.trace,
        extra={
            "objects_considered": [obj.id for obj in objects],
            "selection": (
                "object_ids"
                if object_ids is not None
                else "drawn"
                if n_objects is not None
                else "all"
            ),
            **result.extra,
        },
    )
