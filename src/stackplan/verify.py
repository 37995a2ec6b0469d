"""The judge of every planner in this project: does a plan's tower stand?

A plan is built as a robot would build it (:mod:`stackplan.physics.build`: every object
dynamic, placed one at a time at its target, each left to settle, then a hold) and every object
is judged by how far it moved from its target: fell, tipped, slid, raised, still moving, off
the tower, or planned inside it. The tower *stands* when no object fails.

With placement noise (``noise_mm``, ``noise_deg``) the build is repeated ``trials`` times with
random placement errors, each trial from its own child of the given generator, and the
*standing rate* is the fraction of trials in which the tower stands.

Verification uses the precise ``full`` definition of every object by default and the physics
parameters recorded in the plan. The tower is built in pybullet (the engine the planners use)
or, with ``engine="mujoco"``, in MuJoCo (:mod:`stackplan.physics.mujoco_build`: the same build
and the same failure rules in a second engine, as a cross-check).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError, PlanFileError
from stackplan.physics.build import (
    BuildParams,
    BuildResult,
    ObjectMotion,
    build_tower,
    placement_errors,
)
from stackplan.physics.world import SimParams
from stackplan.planfile import Plan
from stackplan.text import plural

if TYPE_CHECKING:
    from stackplan.export.mjcf import MujocoParams

#: The physics engines a plan can be verified in.
ENGINES = ("pybullet", "mujoco")

log = logging.getLogger(__name__)

REPORT_FORMAT = "stackplan.verify"
REPORT_VERSION = 1

#: Called after the nominal build and after each noise trial with (done, total).
VerifyProgress = Callable[[int, int], None]


@dataclass(frozen=True)
class TrialResult:
    """One noisy build. A trial stops at the first failure, so ``placed`` may be short."""

    index: int
    stands: bool
    placed: int
    failed_object: str | None
    failure: str | None
    max_displacement_mm: float
    max_rotation_deg: float


@dataclass(frozen=True)
class VerifyReport:
    """Result of :func:`verify_plan`.

    ``objects`` describes the nominal build (no placement error); ``trials`` and
    ``standing_rate`` are empty and ``None`` without noise.
    """

    stands: bool
    objects: tuple[ObjectMotion, ...]
    height_m: float
    params: BuildParams
    simulation: SimParams
    seed: int | None
    standing_rate: float | None = None
    trials: tuple[TrialResult, ...] = ()
    seconds: float = 0.0
    plan: Mapping[str, Any] = field(default_factory=dict)
    engine: str = "pybullet"
    engine_parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return len(self.objects)

    @property
    def failures(self) -> tuple[ObjectMotion, ...]:
        return tuple(m for m in self.objects if not m.stands)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": REPORT_FORMAT,
            "version": REPORT_VERSION,
            "engine": self.engine,
            "engine_parameters": dict(self.engine_parameters),
            "stands": self.stands,
            "standing_rate": self.standing_rate,
            "count": self.count,
            "height_m": self.height_m,
            "seed": self.seed,
            "plan": dict(self.plan),
            "parameters": asdict(self.params),
            "simulation": asdict(self.simulation),
            "objects": [asdict(m) for m in self.objects],
            "trials": [asdict(t) for t in self.trials],
            "seconds": self.seconds,
        }


def simulation_from_plan(plan: Plan, *, source: str = "plan") -> SimParams:
    """The physics parameters recorded in ``plan`` (defaults for those it does not record)."""
    known = {f.name for f in dataclasses.fields(SimParams)}
    values = {k: v for k, v in plan.simulation.items() if k in known}
    unknown = sorted(set(plan.simulation) - known)
    if unknown:
        log.warning("%s: ignoring unknown simulation keys %s", source, ", ".join(unknown))
    try:
        return SimParams(**values)
    except (TypeError, ParameterError) as exc:
        raise PlanFileError(f"{source}: bad simulation parameters ({exc})") from None


def verify_plan(
    plan: Plan,
    objects: Sequence[ObjectDef],
    params: BuildParams | None = None,
    *,
    rng: np.random.Generator | int | None = None,
    progress: VerifyProgress | None = None,
    source: str = "plan",
    engine: Literal["pybullet", "mujoco"] = "pybullet",
    mujoco_params: MujocoParams | None = None,
) -> VerifyReport:
    """Build ``plan`` in physics as a robot would and judge whether the tower stands.

    Parameters
    ----------
    plan : Plan
    objects : sequence of ObjectDef
        The definition of each placement, in plan order
        (:func:`stackplan.planfile.load_plan_objects` gives them, hash-checked).
    params : BuildParams, optional
    rng : numpy.random.Generator or int, optional
        Source of the placement errors; an int is a seed (written into the report). Required
        when ``params`` asks for noise.
    progress : callable, optional
        ``progress(done, total)`` once the inputs are checked (``done`` 0), after the
        nominal build and after each noisy trial.
    source : str
        How errors in the plan's simulation parameters name the plan (its path, say).
    engine : {"pybullet", "mujoco"}
        The physics engine that builds the tower (MuJoCo needs the ``mujoco`` package).
    mujoco_params : MujocoParams, optional
        MuJoCo's solver and contact settings (``engine="mujoco"`` only).

    Returns
    -------
    VerifyReport
        Its ``standing_rate`` is ``None`` without noise.
    """
    params = params or BuildParams()
    if engine not in ENGINES:
        raise ParameterError(f"engine must be 'pybullet' or 'mujoco', got {engine!r}")
    if len(objects) != plan.count:
        steps, given = plural(plan.count, "step"), plural(len(objects), "object")
        raise ParameterError(f"the plan has {steps} but {given} given")
    for placement, obj in zip(plan.placements, objects, strict=True):
        if placement.object_id != obj.id:
            raise ParameterError(
                f"step object {placement.object_id!r} was given definition {obj.id!r}"
            )
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    if params.noisy and rng is None:
        raise ParameterError("placement noise needs a random generator or seed")
    generator = np.random.default_rng(rng if rng is not None else 0)
    simulation = simulation_from_plan(plan, source=source)
    total = 1 + (params.trials if params.noisy else 0)
    if progress is not None:
        progress(0, total)
    started = time.perf_counter()
    engine_parameters: dict[str, Any] = {}
    build: Callable[..., BuildResult] = build_tower
    if engine == "mujoco":
        from stackplan.export.mjcf import MujocoParams
        from stackplan.physics.mujoco_build import build_tower_mujoco

        chosen = mujoco_params or MujocoParams()
        engine_parameters = asdict(chosen)
        build = functools.partial(build_tower_mujoco, mujoco_params=chosen)

    nominal = build(plan.placements, objects, params, simulation)
    if progress is not None:
        progress(1, total)

    trials: list[TrialResult] = []
    if params.noisy:
        for index, child in enumerate(generator.spawn(params.trials)):
            errors = placement_errors(plan.count, params, child)
            trial = build(
                plan.placements, objects, params, simulation, errors=errors, stop_on_failure=True
            )
            failed = next((m for m in trial.motions if not m.stands), None)
            trials.append(
                TrialResult(
                    index=index,
                    stands=trial.stands(plan.count),
                    placed=len(trial.motions),
                    failed_object=failed.object_id if failed else None,
                    failure=failed.failure if failed else None,
                    max_displacement_mm=max((m.displacement_mm for m in trial.motions), default=0),
                    max_rotation_deg=max((m.rotation_deg for m in trial.motions), default=0.0),
                )
            )
            if progress is not None:
                progress(index + 2, total)

    return VerifyReport(
        stands=all(m.stands for m in nominal.motions),
        objects=nominal.motions,
        height_m=nominal.height_m,
        params=params,
        simulation=simulation,
        seed=seed,
        standing_rate=(sum(t.stands for t in trials) / len(trials)) if trials else None,
        trials=tuple(trials),
        seconds=time.perf_counter() - started,
        plan={
            "planner": plan.planner,
            "seed": plan.seed,
            "count": plan.count,
            "height_m": plan.height_m,
            "objects_root": plan.objects_root,
            "manifest_sha256": plan.manifest_sha256,
        },
        engine=engine,
        engine_parameters=engine_parameters,
    )
