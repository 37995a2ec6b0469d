"""The stability planner: resting-pose candidates, a stability cost, robustness in the loop,
refinement, and a beam search with lookahead. ``docs/planners.md`` describes it and its
measurements.

One layer of the search (:meth:`StableSearch.expand`) on a partial tower:

1. propose candidates from every remaining object's stable resting poses, yaws and target
   points near the tower's top patch, ranked by the stability cost on terms predicted from the
   geometry alone (:mod:`~stackplan.planning.candidates`, :mod:`~stackplan.planning.landing`);
2. release the best ``simulated`` of them in cheap *screening* releases (only the top of the
   tower dynamic) and score the ones that stand with the measured stability cost
   (:mod:`~stackplan.planning.release`, :mod:`~stackplan.planning.stability`);
3. optionally refine the best few with the cross-entropy method over yaw and offset
   (:mod:`~stackplan.planning.refine`);
4. in order of cost, *confirm* them in a complete release with the whole tower dynamic (only
   these count as valid) and, with ``noise.trials``, judge them under placement noise; keep
   the first ``branch`` that pass, of distinct objects.

The search keeps ``beam_width`` partial towers. Each one's children compete for the next beam,
ranked by the summed cost of their placements, or, with ``lookahead`` > 0, first by how many
further layers a cheap greedy rollout of that depth can still place on them. The answer is the
tallest tower found (the lowest summed cost among equals). With width 1, branch 1 and no
lookahead this is a greedy search.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planning.base import (
    LayerRecord,
    Placement,
    PlanResult,
    ProgressCallback,
    ProgressEvent,
    Status,
)
from stackplan.planning.candidates import (
    Candidate,
    CandidateParams,
    future_load,
    load_position,
    propose,
)
from stackplan.planning.landing import substack_tip_margins
from stackplan.planning.polygons import chebyshev_centre, polygon_area
from stackplan.planning.refine import RefineParams, cross_entropy
from stackplan.planning.registry import register_planner
from stackplan.planning.release import (
    NoiseParams,
    Release,
    ReleaseParams,
    TowerSim,
    TowerState,
)
from stackplan.planning.resting import RestingParams, RestingPose, free_poses, resting_poses
from stackplan.planning.stability import (
    StabilityTerms,
    StabilityWeights,
    contact_tilt,
    cost_breakdown,
    order_share,
    stability_cost,
    substack_margins,
    top_quality,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SearchParams:
    """Shape of the search.

    Attributes
    ----------
    beam_width : int
        Partial towers kept per layer (1: greedy).
    branch : int
        Children (distinct objects) each partial tower contributes to the next layer.
    lookahead : int
        Depth of the greedy rollout that judges each child (0: none).
    lookahead_simulated : int
        Candidates simulated per rollout layer (rollouts skip refinement and noise).
    confirm_limit : int
        Of a layer's screened candidates (best first), at most this many are tried in a
        complete release before the layer gives up.
    max_layers : int or None
        Stop after this many objects.
    """

    beam_width: int = field(default=1, metadata={"help": "partial towers kept per layer"})
    branch: int = field(default=1, metadata={"help": "children per partial tower"})
    lookahead: int = field(default=0, metadata={"help": "depth of the rollout per child"})
    lookahead_simulated: int = field(
        default=6, metadata={"help": "candidates simulated per rollout layer"}
    )
    confirm_limit: int = field(
        default=6, metadata={"help": "best screened candidates tried in complete releases"}
    )
    max_layers: int | None = field(
        default=None, metadata={"help": "stop after this many objects (default: no limit)"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(
            self, ("beam_width", "branch", "lookahead_simulated", "confirm_limit"), minimum=1
        )
        paramcheck.integers(self, ("lookahead",))
        paramcheck.integers(self, ("max_layers",), minimum=1, optional=True)
        paramcheck.typed(self)


_GROUPS: dict[str, type] = {
    "search": SearchParams,
    "candidates": CandidateParams,
    "release": ReleaseParams,
    "noise": NoiseParams,
    "refine": RefineParams,
    "weights": StabilityWeights,
    "resting": RestingParams,
}


@dataclass(frozen=True)
class StableParams:
    """Every parameter of the stability planner, one frozen dataclass per stage."""

    search: SearchParams = field(default_factory=SearchParams)
    candidates: CandidateParams = field(default_factory=CandidateParams)
    release: ReleaseParams = field(default_factory=ReleaseParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    refine: RefineParams = field(default_factory=RefineParams)
    weights: StabilityWeights = field(default_factory=StabilityWeights)
    resting: RestingParams = field(default_factory=RestingParams)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def replace(self, **values: Any) -> StableParams:
        """A copy with ``values`` changed; see :meth:`from_values` for the accepted keys."""
        return _apply(self, values)

    @classmethod
    def from_values(cls, **values: Any) -> StableParams:
        """Build from keys that are either a stage name with a mapping of its fields
        (``weights={"top": 0}``), or a field name (``beam_width=3``), or
        ``"stage.field"`` (``"noise.trials"``); a field name shared by two stages must be
        written with its stage. Unknown keys raise :class:`ParameterError`."""
        return _apply(cls(), values)


def _field_owners() -> dict[str, list[str]]:
    owners: dict[str, list[str]] = {}
    for group, cls in _GROUPS.items():
        for f in dataclasses.fields(cls):
            owners.setdefault(f.name, []).append(group)
    return owners


def _apply(params: StableParams, values: Mapping[str, Any]) -> StableParams:
    changes: dict[str, dict[str, Any]] = {}
    owners = _field_owners()
    for key, value in values.items():
        if key in _GROUPS:
            if isinstance(value, Mapping):
                changes.setdefault(key, {}).update(value)
                continue
            raise ParameterError(f"stable planner: {key!r} must be a mapping of its fields")
        group, _, name = key.rpartition(".")
        if group:
            if group not in _GROUPS or name not in owners or group not in owners[name]:
                raise ParameterError(f"stable planner: unknown parameter {key!r}")
        else:
            found = owners.get(name, [])
            if not found:
                raise ParameterError(f"stable planner: unknown parameter {key!r}")
            if len(found) > 1:
                raise ParameterError(
                    f"stable planner: parameter {key!r} is ambiguous; write "
                    + " or ".join(f"{g}.{name}" for g in found)
                )
            group = found[0]
        changes.setdefault(group, {})[name] = value
    updated = {}
    for group, fields_ in changes.items():
        known = {f.name for f in dataclasses.fields(_GROUPS[group])}
        unknown = sorted(set(fields_) - known)
        if unknown:
            raise ParameterError(f"stable planner: unknown {group} parameter {unknown[0]!r}")
        try:
            updated[group] = dataclasses.replace(getattr(params, group), **fields_)
        except ParameterError as exc:
            raise ParameterError(f"stable planner: {group}.{exc}") from None
    return dataclasses.replace(params, **updated)


@dataclass(frozen=True)
class Child:
    """A standing placement on a partial tower, with how it was judged."""

    candidate: Candidate
    drop: Pose
    release: Release
    terms: StabilityTerms
    cost: float
    noise_standing: float | None = None
    refined: bool = False

    @property
    def state(self) -> TowerState:
        assert self.release.state is not None  # children always keep their state
        return self.release.state


@dataclass(frozen=True)
class Node:
    """A partial tower in the search: its placements and their summed cost."""

    state: TowerState
    placements: tuple[Placement, ...]
    total_cost: float

    @property
    def count(self) -> int:
        return len(self.placements)


@dataclass
class _LayerStats:
    releases: int = 0
    standing: int = 0
    steps: int = 0
    confirmed: int = 0
    unconfirmed: int = 0
    noise_judged: int = 0
    noise_rejected: int = 0
    refine_evaluations: int = 0
    refine_improved: int = 0
    outcomes: dict[str, int] = field(default_factory=dict)

    def count(self, reason: str) -> None:
        self.outcomes[reason] = self.outcomes.get(reason, 0) + 1


class StableSearch:
    """One search over one set of objects: a physics world and the cached resting poses.

    Use as a context manager (it owns a :class:`~stackplan.planning.release.TowerSim`).
    """

    def __init__(
        self,
        objects: Sequence[ObjectDef],
        *,
        params: StableParams,
        simulation: SimParams | None,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
    ) -> None:
        self.params = params
        self.rng = rng
        self.progress = progress
        self.objects = {obj.id: obj for obj in objects}
        if len(self.objects) != len(objects):
            raise ParameterError("the objects to stack have duplicate ids")
        self.order = [obj.id for obj in objects]
        self.resting: dict[str, tuple[RestingPose, ...]] = {}
        for obj in objects:
            mesh = obj.load_mesh()
            plane = resting_poses(mesh, params=params.resting, name=obj.id)
            free = free_poses(
                mesh,
                params.candidates.free_orientations,
                rng=rng,
                params=params.resting,
                name=obj.id,
            )
            self.resting[obj.id] = (*plane[: params.candidates.poses_per_object], *free)
        self.sim = TowerSim(
            objects, simulation=simulation, params=params.release, surfaces=params.resting
        )
        self._layer = 0
        self._tried = 0
        self._total = 0
        self._best_cost: float | None = None

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> StableSearch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- one candidate --------------------------------------------------------------------
    def support_friction(self, state: TowerState) -> float:
        """Friction coefficient of what the next object lands on: the top object, or the
        ground. (The engine's contact friction is the product of the two bodies'.)"""
        if state.count == 0:
            return self.sim.world.params.ground_friction
        return self.objects[state.object_ids[-1]].friction

    def remaining(self, node: Node) -> list[ObjectDef]:
        placed = set(node.state.object_ids)
        return [self.objects[i] for i in self.order if i not in placed]

    def _measure(self, node: Node, candidate: Candidate, release: Release) -> StabilityTerms:
        state = release.state
        assert state is not None
        masses = self.sim.masses(state.object_ids)
        coms = np.array([p.position[:2] for p in state.poses])
        margins = substack_margins(masses, coms, state.interfaces)
        tip = self.params.candidates.tip_deg
        if tip > 0:
            # the polygon of contact points cannot see rolling: bound it by the tip test of
            # every sub-stack at rest (see stackplan.planning.landing.tip_margin)
            cp = self.params.candidates
            centre, _ = chebyshev_centre(state.top.polygon_xy)
            load_kg = future_load(self.remaining(node), candidate.object_id, cp)
            rotated = [
                p.rotation.apply(self.sim.surface_points(i))
                for i, p in zip(state.object_ids, state.poses, strict=True)
            ]
            xyz = np.array([p.position for p in state.poses])
            supports = [state.support(i) for i in range(state.count)]
            alone = substack_tip_margins(
                rotated, xyz, masses, supports, tip_rad=np.radians(tip), band_m=cp.band_m
            )
            loaded = substack_tip_margins(
                rotated,
                xyz,
                masses,
                supports,
                tip_rad=np.radians(tip),
                band_m=cp.band_m,
                load_kg=load_kg,
                load_xyz=load_position(centre, state.top.height_m, cp),
            )
            margins = np.minimum(margins, alone)
            margins[:-1] = np.minimum(margins[:-1], loaded[:-1])
            loaded_own = float(loaded[-1])
        else:
            loaded_own = np.inf
        obj = self.objects[candidate.object_id]
        others = [o.volume_m3 for o in self.remaining(node) if o.id != obj.id]
        return StabilityTerms(
            margin_m=float(margins[-1]),
            substack_margin_m=float(min(margins[:-1].min(initial=np.inf), loaded_own)),
            tilt_rad=contact_tilt(release.normals, release.forces),
            friction=obj.friction * self.support_friction(node.state),
            shift_m=release.shift_m,
            rock_rad=release.rock_rad,
            top_quality=top_quality(state.top, self.params.weights),
            order=order_share(obj.volume_m3, others),
        )

    def evaluate(
        self,
        node: Node,
        candidate: Candidate,
        stats: _LayerStats,
        *,
        screen: bool = True,
        drop: Pose | None = None,
    ) -> Child | None:
        """Drop and release ``candidate`` on ``node``; a :class:`Child` if the tower stands.

        ``screen`` asks for a cheap screening release (see
        :meth:`~stackplan.planning.release.TowerSim.release`); ``drop`` reuses a drop pose.
        """
        if drop is None:
            drop = self.sim.drop_pose(
                node.state, candidate.object_id, candidate.rotation, candidate.target_xy
            )
        steps_before = self.sim.steps_total
        release = self.sim.release(node.state, candidate.object_id, drop, keep=True, screen=screen)
        stats.releases += 1
        stats.steps += self.sim.steps_total - steps_before
        stats.count(release.reason if screen else f"confirm: {release.reason}")
        self._tried += 1
        child = None
        if release.stands:
            stats.standing += 1
            terms = self._measure(node, candidate, release)
            cost = stability_cost(terms, self.params.weights)
            child = Child(candidate, drop, release, terms, cost)
            if self._best_cost is None or child.cost < self._best_cost:
                self._best_cost = child.cost
        if self.progress is not None:
            self.progress(
                ProgressEvent(
                    layer=self._layer,
                    candidates_tried=self._tried,
                    candidates_total=max(self._total, self._tried),
                    best_cost=self._best_cost,
                    placed=node.count,
                )
            )
        return child

    def confirm(self, node: Node, child: Child, stats: _LayerStats) -> Child | None:
        """The complete release (whole tower dynamic, full hold) of a screened child."""
        if child.release.complete:
            return child
        self.discard(child)
        stats.confirmed += 1
        confirmed = self.evaluate(node, child.candidate, stats, screen=False, drop=child.drop)
        if confirmed is None:
            stats.unconfirmed += 1
            return None
        return dataclasses.replace(confirmed, refined=child.refined)

    def discard(self, child: Child) -> None:
        if child.release.state is not None:
            self.sim.forget(child.release.state)

    # -- one layer ------------------------------------------------------------------------
    def expand(
        self,
        node: Node,
        *,
        keep: int,
        stats: _LayerStats,
        simulated: int | None = None,
        thorough: bool = True,
    ) -> list[Child]:
        """The best ``keep`` standing children of ``node`` with distinct objects, best first.

        ``thorough`` adds refinement and the noise check (rollouts go without them).
        """
        p = self.params
        remaining = self.remaining(node)
        if not remaining:
            return []
        candidate_params = p.candidates
        if simulated is not None:
            candidate_params = dataclasses.replace(candidate_params, simulated=simulated)
        candidates = propose(
            node.state,
            remaining,
            self.resting,
            tower_masses_kg=self.sim.masses(node.state.object_ids),
            heightmap=self.sim.heightmap(node.state),
            points={i: self.sim.surface_points(i) for i in self.objects},
            support_friction=self.support_friction(node.state),
            params=candidate_params,
            weights=p.weights,
            rng=self.rng,
        )
        children = [c for c in (self.evaluate(node, cand, stats) for cand in candidates) if c]
        children.sort(key=lambda c: c.cost)
        if thorough and p.refine.refined:
            children = self._refine(node, children, stats)
        accepted: list[Child] = []
        rejected: set[str] = set()  # objects that failed the noise check: their other poses
        judged = 0  # are mostly the same placement turned, not worth judging again
        tried = 0  # complete releases attempted
        for screened in children:
            if (
                len(accepted) >= keep
                or screened.candidate.object_id in rejected
                or any(a.candidate.object_id == screened.candidate.object_id for a in accepted)
            ):
                self.discard(screened)
                continue
            if tried >= p.search.confirm_limit:
                self.discard(screened)
                continue
            tried += 1
            child = self.confirm(node, screened, stats) if thorough else screened
            if child is None:
                continue
            if thorough and p.noise.trials:
                if judged >= p.noise.judged:
                    self.discard(child)
                    continue
                judged += 1
                stats.noise_judged += 1
                rate = self.sim.noisy_standing(
                    node.state,
                    child.candidate.object_id,
                    child.release.pose,
                    params=p.noise,
                    rng=self.rng,
                )
                if rate < p.noise.min_standing:
                    stats.noise_rejected += 1
                    rejected.add(child.candidate.object_id)
                    self.discard(child)
                    continue
                child = dataclasses.replace(child, noise_standing=rate)
            accepted.append(child)
        return accepted

    def _refine(self, node: Node, children: list[Child], stats: _LayerStats) -> list[Child]:
        p = self.params.refine
        out = list(children)
        for index in range(min(p.refined, len(children))):
            start = children[index]
            cand = start.candidate

            def attempt(x: np.ndarray, cand: Candidate = cand) -> tuple[float, Child] | None:
                moved = cand.moved(yaw_rad=float(x[0]), target_xy=x[1:])
                child = self.evaluate(node, moved, stats)
                return None if child is None else (child.cost, child)

            result = cross_entropy(
                attempt,
                np.array([cand.yaw_rad, *cand.target_xy]),
                start.cost,
                start,
                params=p,
                rng=self.rng,
                discard=self.discard,
            )
            stats.refine_evaluations += result.evaluations
            if result.improved:
                stats.refine_improved += 1
                self.discard(start)
                out[index] = dataclasses.replace(result.best, refined=True)
        out.sort(key=lambda c: c.cost)
        return out

    def grow(self, node: Node, child: Child) -> Node:
        """``node`` with ``child`` placed on top."""
        release = child.release
        layer = node.count
        breakdown = cost_breakdown(child.terms, self.params.weights)
        placement = Placement(
            object_id=child.candidate.object_id,
            pose=release.pose,
            cost=child.cost,
            support_area_m2=polygon_area(release.support_xy),
            kinetic_energy_j=release.kinetic_energy_j,
            extra={
                "layer": layer,
                "terms": child.terms.as_dict(),
                "cost_terms": breakdown,
                "predicted_cost": child.candidate.predicted_cost,
                "resting_pose": child.candidate.resting.index,
                "resting_probability": child.candidate.resting.probability,
                "yaw_rad": child.candidate.yaw_rad,
                "aligned": child.candidate.aligned,
                "target_xy": [float(v) for v in child.candidate.target_xy],
                "refined": child.refined,
                "noise_standing": child.noise_standing,
                "settle_steps": release.steps,
                "support_polygon_xy": [[float(x), float(y)] for x, y in release.support_xy],
            },
        )
        return Node(
            state=child.state,
            placements=(*node.placements, placement),
            total_cost=node.total_cost + child.cost,
        )

    # -- lookahead ------------------------------------------------------------------------
    def rollout(self, node: Node, stats: _LayerStats) -> tuple[int, float]:
        """Greedy layers a cheap rollout of ``lookahead`` depth places on ``node``, and their
        summed cost."""
        depth = 0
        cost = 0.0
        current = node
        made: list[TowerState] = []
        for _ in range(self.params.search.lookahead):
            children = self.expand(
                current,
                keep=1,
                stats=stats,
                simulated=self.params.search.lookahead_simulated,
                thorough=False,
            )
            if not children:
                break
            depth += 1
            cost += children[0].cost
            made.append(children[0].state)
            current = Node(children[0].state, current.placements, 0.0)
        for state in made:
            self.sim.forget(state)
        return depth, cost

    # -- the search -----------------------------------------------------------------------
    def run(self) -> PlanResult:
        p = self.params.search
        start = time.perf_counter()
        beams = [Node(self.sim.empty(), (), 0.0)]
        finished: list[Node] = []
        trace: list[LayerRecord] = []
        limit = len(self.objects) if p.max_layers is None else min(p.max_layers, len(self.objects))
        while beams and beams[0].count < limit:
            layer = beams[0].count
            self._layer, self._tried, self._best_cost = layer, 0, None
            self._total = len(beams) * self.params.candidates.simulated
            began = time.perf_counter()
            stats = _LayerStats()
            ranked: list[tuple[tuple[float, float], int, Node]] = []
            for node in beams:
                children = self.expand(node, keep=p.branch, stats=stats)
                if not children:
                    finished.append(node)
                    continue
                for child in children:
                    grown = self.grow(node, child)
                    ahead, ahead_cost = self.rollout(grown, stats) if p.lookahead else (0, 0.0)
                    key = (-float(ahead), grown.total_cost + ahead_cost)
                    ranked.append((key, len(ranked), grown))
            ranked.sort(key=lambda item: (item[0], item[1]))
            kept = [node for _, _, node in ranked[: p.beam_width]]
            for _, _, node in ranked[p.beam_width :]:
                self.sim.forget(node.state)
            best = kept[0] if kept else None
            trace.append(
                LayerRecord(
                    layer=layer,
                    candidates=stats.releases,
                    valid=stats.standing,
                    best_cost=None if best is None else best.placements[-1].cost,
                    chosen=None if best is None else best.placements[-1].object_id,
                    seconds=time.perf_counter() - began,
                    extra={
                        "outcomes": dict(sorted(stats.outcomes.items())),
                        "steps": stats.steps,
                        "beams": len(kept),
                        "confirmed": stats.confirmed,
                        "unconfirmed": stats.unconfirmed,
                        "noise_judged": stats.noise_judged,
                        "noise_rejected": stats.noise_rejected,
                        "refine_evaluations": stats.refine_evaluations,
                        "refine_improved": stats.refine_improved,
                    },
                )
            )
            log.info(
                "layer %d: %d of %d releases stood, kept %d towers (%.2f s)",
                layer,
                stats.standing,
                stats.releases,
                len(kept),
                trace[-1].seconds,
            )
            beams = kept
        finished.extend(beams)
        best = min(finished, key=lambda n: (-n.count, n.total_cost))
        if best.count == len(self.objects):
            status = Status.ALL_PLACED
        elif p.max_layers is not None and best.count >= p.max_layers:
            status = Status.LIMIT_REACHED
        else:
            status = Status.NO_VALID_CANDIDATE
        return PlanResult(
            placements=best.placements,
            status=status,
            trace=tuple(trace),
            planning_seconds=time.perf_counter() - start,
        )


def stable_search(
    objects: Sequence[ObjectDef],
    *,
    rng: np.random.Generator,
    params: StableParams | None = None,
    simulation: SimParams | None = None,
    progress: ProgressCallback | None = None,
) -> PlanResult:
    """Plan a tower of ``objects`` with the stability planner (see the module docstring)."""
    with StableSearch(
        objects,
        params=params or StableParams(),
        simulation=simulation,
        rng=rng,
        progress=progress,
    ) as search:
        return search.run()


class StablePlanner:
    """The stability planner behind the :class:`~stackplan.planning.base.Planner` interface."""

    def __init__(
        self,
        params: StableParams | None = None,
        *,
        simulation: SimParams | None = None,
        name: str = "stable",
    ) -> None:
        self.params = params or StableParams()
        self.simulation = simulation or SimParams()
        self.name = name

    def parameters(self) -> dict[str, Any]:
        return self.params.to_dict()

    def plan(
        self,
        objects: Sequence[ObjectDef],
        *,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
    ) -> PlanResult:
        return stable_search(
            objects, rng=rng, params=self.params, simulation=self.simulation, progress=progress
        )


def _factory(name: str, defaults: Mapping[str, Any]):
    def make(*, simulation: SimParams | None = None, **parameters: Any) -> StablePlanner:
        params = StableParams.from_values(**defaults).replace(**parameters)
        return StablePlanner(params, simulation=simulation, name=name)

    return make


#: The registered variants (name -> parameters over the defaults).
VARIANTS: dict[str, dict[str, Any]] = {
    # the full planner: every placement must also stand under placement noise
    "stable": {"noise.trials": 3},
    # the same without the noise check: taller towers, more fragile under noise
    "stable-tall": {"noise.trials": 0},
    # the full planner with a beam of 2 partial towers, 2 children each
    "stable-beam": {"noise.trials": 3, "beam_width": 2, "branch": 2},
}

#: The rungs of the ablation (``benchmarks/planners_bench.py --ablation``), each adding one idea
#: to the one before; every rung runs the ``stable`` planner with these parameters.
ABLATION: tuple[tuple[str, dict[str, Any]], ...] = (
    # resting-pose candidates, the stability cost, the whole tower dynamic in every release;
    # margins predicted by treating base and top as planes
    ("1-resting+cost", {"predictor": "flat", "tip_deg": 0.0, "noise.trials": 0}),
    # + lowering the candidate onto a height map of the tower to predict its support
    ("2-landing", {"predictor": "landing", "tip_deg": 0.0, "noise.trials": 0}),
    # + the tip test of the candidate and of every sub-stack (rolling on curved contacts)
    ("3-tip", {"tip_deg": 4.0, "load_share": 0.0, "noise.trials": 0}),
    # + a virtual load on the new top in the sub-stack tip tests (a base for what comes)
    ("4-load", {"tip_deg": 4.0, "load_share": 1.0, "noise.trials": 0}),
    # + robustness in the loop: the best placements must also stand under placement noise
    ("5-noise", {"noise.trials": 3}),
    # + cross-entropy refinement of the two best placements per layer
    ("6-refine", {"noise.trials": 3, "refine.refined": 2}),
    # + beam search (2 towers, 2 children each)
    ("7-beam", {"noise.trials": 3, "beam_width": 2, "branch": 2}),
)

for _name, _defaults in VARIANTS.items():
    register_planner(_name, _factory(_name, _defaults))
