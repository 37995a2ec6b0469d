"""Simulated execution of a plan: a robot with placement errors builds it, open or closed loop.

Each trial is one build as ``stackplan verify`` builds a plan (:mod:`stackplan.physics.build`:
every object dynamic, released at its target and left to settle, then a hold), with a random
placement error for every placement (:func:`~stackplan.physics.build.placement_errors`, the
error model of ``verify --noise-mm/--noise-deg``). The robot stops at the first placement after
which some object has failed (fell, tipped, slid, ...).

* **open loop**: every object goes to its planned target.
* **closed loop**: after each placement the tower is observed (every object's settled pose,
  moved by an observation error drawn from the same model with ``observe_noise_mm`` and
  ``observe_noise_deg``) and the rest of the plan's objects are re-planned on the tower as
  observed (:func:`~stackplan.planning.api.run_planner` with ``observed``, the machinery of
  ``stackplan replan``); the next object and its target come from the new plan. A new plan
  that reaches fewer objects than the plan being followed is not taken: the robot goes on with
  the followed plan's next target (so closed loop aims as high as open loop).

Per trial: the *count standing* (objects from the bottom up that stand at the end: the tower
the robot leaves), whether the planned count stands, and the seconds spent re-planning. Trial
``i`` draws everything from child ``i`` of ``numpy.random.default_rng(seed)``, and the
placement error of the ``k``-th placement is the same draw in both modes, so open and closed
loop meet the same errors.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef, ObjectSet
from stackplan.errors import ParameterError, PlanFileError
from stackplan.observation import Observation
from stackplan.physics.build import (
    BuildParams,
    TowerBuild,
    placement_errors,
    rotation_deg,
    with_error,
)
from stackplan.physics.camera import Lighting, capture
from stackplan.physics.pose import Pose
from stackplan.physics.world import World
from stackplan.planfile import Placement, Plan, Status, resolve_plan_objects
from stackplan.planning.api import run_planner
from stackplan.planning.registry import make_planner
from stackplan.render import RenderParams, build_scene, compose, tower_bounds, tower_cameras
from stackplan.verify import simulation_from_plan

REPORT_FORMAT = "stackplan.execute"
REPORT_VERSION = 1

#: Called after each trial with (done, total).
ExecuteProgress = Callable[[int, int], None]


@dataclass(frozen=True)
class ExecuteParams:
    """How the simulated robot builds a plan."""

    trials: int = field(default=10, metadata={"help": "simulated builds"})
    noise_mm: float = field(default=2.0, metadata={"help": "std of the placement error, mm"})
    noise_deg: float = field(
        default=2.0, metadata={"help": "std of each rotation-error component, degrees"}
    )
    loop: Literal["open", "closed"] = field(
        default="open", metadata={"help": "open: targets as planned; closed: re-plan each step"}
    )
    observe_noise_mm: float = field(
        default=0.0, metadata={"help": "closed loop: std of the observation error, mm"}
    )
    observe_noise_deg: float = field(
        default=0.0, metadata={"help": "closed loop: std of the observation's rotation, degrees"}
    )
    judge: Literal["release", "settled"] = field(
        default="release",
        metadata={
            "help": "release: verify's limits from where each object was released; settled: "
            "from where it settled after its own placement (a stone released tilted that "
            "settles back is not 'tipped')"
        },
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("trials",), minimum=1)
        paramcheck.numbers(self, ("noise_mm", "noise_deg", "observe_noise_mm", "observe_noise_deg"))
        paramcheck.one_of(self, "loop", ("open", "closed"))
        paramcheck.one_of(self, "judge", ("release", "settled"))
        paramcheck.typed(self)


@dataclass(frozen=True)
class ReplanRecord:
    """One re-planning of a closed-loop trial, after ``placed`` placements."""

    placed: int
    seed: int
    seconds: float
    planned: int  # objects the new plan puts on the observed tower
    next_object: str | None  # what the robot places next (None: nothing left to place)
    #: "replanned": the new plan is followed; "kept: fewer": it reached fewer objects than the
    #: plan followed, which is kept
    outcome: str


@dataclass(frozen=True)
class ExecutionTrial:
    """One simulated build.

    ``standing`` counts the objects from the bottom up that stand at the end; ``poses`` is
    where every placed object was after each placement settled and, last, after the hold (for
    pictures; not written to JSON).
    """

    index: int
    objects: tuple[str, ...]  # in the order placed
    placed: int
    standing: int
    stands: bool  # the planned count stands
    failed_object: str | None
    failure: str | None
    replans: tuple[ReplanRecord, ...] = ()
    poses: tuple[tuple[Pose, ...], ...] = field(default=(), repr=False)

    @property
    def replan_seconds(self) -> float:
        return sum((r.seconds for r in self.replans), 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "objects": list(self.objects),
            "placed": self.placed,
            "standing": self.standing,
            "stands": self.stands,
            "failed_object": self.failed_object,
            "failure": self.failure,
            "replan_seconds": self.replan_seconds,
            "replans": [asdict(r) for r in self.replans],
        }


@dataclass(frozen=True)
class ExecuteReport:
    """The result of :func:`execute_plan` over its trials."""

    planned: int
    params: ExecuteParams
    build: BuildParams
    replan_parameters: Mapping[str, Any]
    seed: int
    trials: tuple[ExecutionTrial, ...]
    seconds: float
    plan: Mapping[str, Any] = field(default_factory=dict)

    @property
    def mean_standing(self) -> float:
        return float(np.mean([t.standing for t in self.trials]))

    @property
    def standing_rate(self) -> float:
        """Share of trials in which the planned count stands."""
        return sum(t.stands for t in self.trials) / len(self.trials)

    @property
    def near_rate(self) -> float:
        """Share of trials standing at the planned count or one lower."""
        return sum(t.standing >= self.planned - 1 for t in self.trials) / len(self.trials)

    @property
    def replan_seconds(self) -> float:
        """Mean seconds of re-planning per trial."""
        return float(np.mean([t.replan_seconds for t in self.trials]))

    @property
    def replans(self) -> int:
        """How many times the planner ran (over all trials)."""
        return sum(len(t.replans) for t in self.trials)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": REPORT_FORMAT,
            "version": REPORT_VERSION,
            "planned": self.planned,
            "mean_standing": self.mean_standing,
            "standing_rate": self.standing_rate,
            "near_rate": self.near_rate,
            "replan_seconds_per_trial": self.replan_seconds,
            "replans": self.replans,
            "seed": self.seed,
            "plan": dict(self.plan),
            "parameters": asdict(self.params),
            "build": asdict(self.build),
            "replan_parameters": dict(self.replan_parameters),
            "trials": [t.to_dict() for t in self.trials],
            "seconds": self.seconds,
        }


def replan_parameters_of(
    plan: Plan, overrides: Mapping[str, Any] | None = None, *, source: str = "plan"
) -> dict[str, Any]:
    """The contact planner's parameters for re-plans of ``plan`` (read from ``source``): the
    plan's own (when ``contact`` made it, else the defaults), updated with ``overrides``.

    A plan whose own parameters this version's planner does not take (a plan from an older
    version, say) is a :class:`PlanFileError` naming ``source``; bad ``overrides`` are a
    :class:`ParameterError`."""
    base = dict(plan.parameters) if plan.planner == "contact" else {}
    try:
        make_planner("contact", base)
    except ParameterError as exc:
        raise PlanFileError(
            f"{source}: its planner parameters do not fit this version's contact planner, "
            f"to re-plan with ({exc}); plan it again"
        ) from None
    if not overrides:
        return base
    parameters = {**base, **dict(overrides)}
    make_planner("contact", parameters)
    return parameters


def _observe(
    build: TowerBuild, params: ExecuteParams, rng: np.random.Generator
) -> tuple[Observation, ...]:
    """Every object's pose now, moved by an observation error."""
    poses = build.poses()
    noise = BuildParams(noise_mm=params.observe_noise_mm, noise_deg=params.observe_noise_deg)
    errors = placement_errors(len(poses), noise, rng)
    return tuple(
        Observation(body.obj.id, with_error(pose, error) if noise.noisy else pose)
        for body, pose, error in zip(build.bodies, poses, errors, strict=True)
    )


def _settled_failures(build: TowerBuild, poses: Sequence[Sequence[Pose]]) -> list[str | None]:
    """Each object's failure judged from where it settled after its own placement
    (``poses[i][i]``): it *fell* (dropped farther than ``displacement_mm`` below its release,
    while settling or later), came *off tower* (touched the ground, not being the first),
    *moved* or *turned* farther than ``displacement_mm`` / ``rotation_deg`` since it settled,
    or is still *moving* at the end of the hold; None where it stands."""
    p = build.params
    motions = build.result().motions
    now = build.poses()
    failures: list[str | None] = []
    for i, m in enumerate(motions):
        settled = poses[i][i]
        moved_mm = float(np.linalg.norm(now[i].position - settled.position)) * 1000.0
        turned = rotation_deg(now[i].rotation, settled.rotation)
        failures.append(
            "fell"
            if m.drop_mm > p.displacement_mm
            else "off tower"
            if build.grounded[i]
            else "moved"
            if moved_mm > p.displacement_mm
            else "turned"
            if turned > p.rotation_deg
            else "moving"
            if build.finished and m.final_speed_mm_s > p.speed_mm_s
            else None
        )
    return failures


def _trial(
    index: int,
    plan: Plan,
    object_set: ObjectSet,
    by_id: Mapping[str, ObjectDef],
    params: ExecuteParams,
    build_params: BuildParams,
    replan_parameters: Mapping[str, Any],
    rng: np.random.Generator,
) -> ExecutionTrial:
    simulation = simulation_from_plan(plan)
    place_rng, observe_rng, replan_rng = rng.spawn(3)
    noise = dataclasses.replace(build_params, noise_mm=params.noise_mm, noise_deg=params.noise_deg)
    errors = placement_errors(plan.count, noise, place_rng)
    steps: list[Placement] = list(plan.placements)
    replans: list[ReplanRecord] = []
    poses: list[tuple[Pose, ...]] = []
    with TowerBuild(build_params, simulation, nominal=not noise.noisy) as build:
        ok = True
        while ok and len(build) < len(steps):
            k = len(build)
            step = steps[k]
            ok = build.place(step, by_id[step.object_id], errors[k] if noise.noisy else None)
            poses.append(build.poses())
            if params.judge == "settled":
                ok = not any(_settled_failures(build, poses))
            if ok and params.loop == "closed" and len(build) < plan.count:
                observed = _observe(build, params, observe_rng)
                placed = [o.object_id for o in observed]
                remaining = [i for i in plan.object_ids if i not in placed]
                seed = int(replan_rng.integers(2**32))
                started = time.perf_counter()
                new = run_planner(
                    object_set,
                    planner="contact",
                    parameters=replan_parameters,
                    seed=seed,
                    object_ids=[*placed, *remaining],
                    simulation=simulation,
                    observed=observed,
                )
                seconds = time.perf_counter() - started
                # a new plan that reaches fewer objects than the one followed is not taken
                fewer = new.count < len(steps)
                if not fewer:
                    steps = list(new.placements)
                replans.append(
                    ReplanRecord(
                        placed=len(placed),
                        seed=seed,
                        seconds=seconds,
                        planned=new.count - len(placed),
                        next_object=steps[k + 1].object_id if len(steps) > k + 1 else None,
                        outcome="kept: fewer" if fewer else "replanned",
                    )
                )
        if ok:
            build.hold()
            poses.append(build.poses())
        result = build.result()
        failures = (
            _settled_failures(build, poses)
            if params.judge == "settled"
            else [m.failure for m in result.motions]
        )
    standing = next((i for i, f in enumerate(failures) if f), len(failures))
    return ExecutionTrial(
        index=index,
        objects=tuple(m.object_id for m in result.motions),
        placed=len(result.motions),
        standing=standing,
        stands=standing == plan.count,
        failed_object=result.motions[standing].object_id if standing < len(failures) else None,
        failure=failures[standing] if standing < len(failures) else None,
        replans=tuple(replans),
        poses=tuple(poses),
    )


def execute_plan(
    plan: Plan,
    object_set: ObjectSet,
    params: ExecuteParams | None = None,
    *,
    seed: int = 0,
    build: BuildParams | None = None,
    replan_overrides: Mapping[str, Any] | None = None,
    progress: ExecuteProgress | None = None,
    source: str = "plan",
) -> ExecuteReport:
    """Build ``plan`` ``params.trials`` times as a robot with placement errors would.

    Parameters
    ----------
    plan : Plan
    object_set : ObjectSet
        The plan's objects set (the objects are hash-checked against the plan).
    params : ExecuteParams, optional
    seed : int
        Trial ``i`` draws its placement errors, observation errors and re-planning seeds from
        child ``i`` of ``numpy.random.default_rng(seed)``.
    build : BuildParams, optional
        How each build settles and judges (verify's defaults); its noise fields are ignored.
    replan_overrides : mapping, optional
        Closed loop: contact planner parameters that replace the plan's for the re-plans (a
        cheaper budget, say).
    progress : callable, optional
        ``progress(done, total)`` after each trial.
    """
    params = params or ExecuteParams()
    build_params = build or BuildParams()
    if not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    objects = resolve_plan_objects(plan, object_set, source=source)
    by_id = {obj.id: obj for obj in objects}
    simulation_from_plan(plan, source=source)  # bad physics parameters fail before any trial
    replan_parameters = (
        replan_parameters_of(plan, replan_overrides, source=source)
        if params.loop == "closed"
        else {}
    )
    started = time.perf_counter()
    trials = []
    children = np.random.default_rng(seed).spawn(params.trials)
    for index, child in enumerate(children):
        trials.append(
            _trial(index, plan, object_set, by_id, params, build_params, replan_parameters, child)
        )
        if progress is not None:
            progress(index + 1, params.trials)
    return ExecuteReport(
        planned=plan.count,
        params=params,
        build=build_params,
        replan_parameters=replan_parameters,
        seed=seed,
        trials=tuple(trials),
        seconds=time.perf_counter() - started,
        plan={
            "planner": plan.planner,
            "seed": plan.seed,
            "count": plan.count,
            "objects": list(plan.object_ids),
            "objects_root": plan.objects_root,
            "manifest_sha256": plan.manifest_sha256,
        },
    )


def render_trial(
    trial: ExecutionTrial,
    object_set: ObjectSet,
    params: RenderParams | None = None,
    *,
    title: str = "",
) -> list[np.ndarray]:
    """One picture per placement of ``trial`` (the tower as it settled) and one after the hold,
    all framed by the cameras of the tower's last state.

    Returns
    -------
    list of (H, W, 3) uint8
    """
    params = params or RenderParams()
    if not trial.poses:
        raise ParameterError(f"trial {trial.index} has no recorded poses to render")
    final = trial.poses[-1]
    scene = Plan(
        placements=tuple(
            Placement(i, pose, 0.0, 0.0, 0.0) for i, pose in zip(trial.objects, final, strict=True)
        ),
        planner="",
        parameters={},
        simulation={},
        seed=0,
        status=Status.ALL_PLACED,
        objects_root="",
        manifest_sha256="",
        object_hashes={},
        height_m=0.0,
        planning_seconds=0.0,
    )
    frames = []
    with World() as world:
        bodies = build_scene(world, scene, [object_set.get(i) for i in trial.objects])
        cameras = tower_cameras(tower_bounds(world, bodies), params)
        hidden = Pose(np.array([0.0, 0.0, -100.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        lighting = Lighting(shadow=params.shadow)
        for number, poses in enumerate(trial.poses, 1):
            for k, body in enumerate(bodies):
                world.set_pose(body, poses[k] if k < len(poses) else hidden)
            last = number == len(trial.poses)
            verdict = (
                "stands"
                if trial.stands
                else f"{trial.failed_object} {trial.failure}, {trial.standing} standing"
            )
            if last and len(trial.poses) > trial.placed:
                caption = f"{title}after the hold: {verdict}"
            else:
                caption = f"{title}placed {number}: {trial.objects[number - 1]}"
                if last:
                    caption += f" · {verdict}"
            views = [capture(world, c, lighting=lighting).rgb for c in cameras]
            frames.append(compose(views, caption if params.caption else None))
    return frames
