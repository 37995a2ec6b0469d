"""The ``contact`` planner: placements found on the tower's actual top, screened by statics,
checked in physics only for the finalists, with a beam over the order.

1. **Candidates from geometry** (:mod:`~stackplan.planning.placement`): every remaining object,
   in its ``resting`` most probable resting poses and ``random`` random orientations, each at
   ``yaws`` yaws, is lowered onto the tower's top height map at every offset of a lattice over
   the top stone; at the ``per_orientation`` offsets with the best support it is settled on its
   contacts by a small tilt and screened by statics (centre of mass inside the contact polygon
   of its own contacts and of every interface below, forces inside the friction cones).
2. **Ranking**: statics margin plus ``top_weight`` times the radius of the flat top the
   placement leaves for the next stone.
3. **Physics for finalists**: down that ranking, the first ``finalists`` candidates whose
   contact forces fit inside the friction cones (for the stone and for every stone below under
   the added load) are built into the tower as ``stackplan verify`` builds one (every object
   dynamic, released at its target and left to settle): nominally, then, at the pose the stone
   came to rest at, on each of ``noise_trials`` builds of the tower kept with their own
   placement errors (``noise_mm``, ``noise_deg``; a fresh error for the new stone), and it must
   stand in every one. The first that does is placed: its resting pose becomes its target, and
   the noisy builds grow with it, so every later check meets the errors of the stones below.
4. **A beam over the order**: the ``beam`` best partial towers (by count, then score) are
   grown a layer at a time; each may pass up to ``beam`` children to the next layer.
5. **Confirmation**: the tallest tower found is built as verify builds it (full times) and
   ``confirm_trials`` times from the ground up with fresh placement errors; while it falls
   nominally or in more than one in ten noisy builds, its top stone is dropped. So a plan
   stands in verify's nominal build by construction.

**From an observed tower** (``observed``, for ``stackplan replan`` and closed-loop execution):
the search's first node is that tower, each observed object released at its observed pose
(all dynamic) and settled; the observed objects get no placement error in the noisy builds,
the confirmation never drops them, and the plan's first steps are theirs.

The search's builds move on once the tower is at rest (``REST_SPEED_MM_S``); only the
confirmation's nominal build runs verify's full times.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.observation import Observation
from stackplan.physics.build import BuildParams, TowerBuild, placement_errors
from stackplan.physics.world import SimParams
from stackplan.planfile import LayerRecord, Placement, Status
from stackplan.planning.base import PlanResult, ProgressCallback, ProgressEvent
from stackplan.planning.placement import (
    CONTACT_TOL_M,
    Candidate,
    Shape,
    Tower,
    candidates,
    holds_by_friction,
    shape_of,
    tower_of,
)

log = logging.getLogger(__name__)

#: The search's builds move on once every object is slower than this (mm/s); the final
#: confirmation runs verify's full times.
REST_SPEED_MM_S = 5.0

#: The judge the search builds its checks with: ``builder(params, simulation, nominal=...,
#: rest_speed_mm_s=...)`` gives a :class:`~stackplan.physics.build.TowerBuild` (or anything that
#: places, holds and says whether it stands as one does).
Builder = Callable[..., TowerBuild]


@dataclass(frozen=True)
class ContactParams:
    """Parameters of the ``contact`` planner: the candidates it makes per object, the finalists
    it checks in physics, and the placement errors those checks and the final confirmation
    meet (the steps are in the module docstring)."""

    resting: int = field(default=4, metadata={"help": "resting poses tried per object"})
    random: int = field(default=4, metadata={"help": "random orientations tried per object"})
    yaws: int = field(default=6, metadata={"help": "yaws tried per orientation"})
    per_orientation: int = field(
        default=2, metadata={"help": "offsets settled and screened per orientation"}
    )
    top_weight: float = field(
        default=0.3, metadata={"help": "weight of the flat top a placement leaves, in the rank"}
    )
    finalists: int = field(
        default=15, metadata={"help": "candidates checked in physics per tower and layer"}
    )
    noise_trials: int = field(default=2, metadata={"help": "noisy builds a finalist must stand in"})
    noise_mm: float = field(default=2.0, metadata={"help": "placement error of the checks, mm"})
    noise_deg: float = field(
        default=2.0, metadata={"help": "placement error of the checks, degrees"}
    )
    beam: int = field(default=1, metadata={"help": "partial towers kept per layer"})
    confirm_trials: int = field(
        default=10, metadata={"help": "noisy builds of the final tower (0: none)"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("resting", "random", "noise_trials", "confirm_trials"))
        paramcheck.integers(self, ("yaws", "per_orientation", "finalists", "beam"), minimum=1)
        paramcheck.numbers(self, ("top_weight", "noise_mm", "noise_deg"))
        paramcheck.typed(self)
        if self.resting + self.random == 0:
            raise ParameterError("resting and random are both 0: no orientation to try")


@dataclass
class _Node:
    """A partial tower of the beam, with its build kept alive."""

    objects: list[ObjectDef]
    placements: list[Placement]
    build: TowerBuild | None  # nominal
    noisy: list[TowerBuild] = field(default_factory=list)  # with placement errors
    score: float = 0.0
    observed: int = 0  # the first placements are an observed tower: no errors, never dropped

    @property
    def count(self) -> int:
        return len(self.placements)

    def close(self) -> None:
        for build in [self.build, *self.noisy]:
            if build is not None:
                build.close()
        self.build, self.noisy = None, []


@dataclass(frozen=True)
class _Child:
    parent: _Node
    candidate: Candidate
    placement: Placement
    errors: tuple  # the placement error of each of the parent's noisy builds


class ContactPlanner:
    """See the module docstring."""

    name = "contact"

    def __init__(
        self,
        params: ContactParams | None = None,
        *,
        simulation: SimParams | None = None,
        builder: Builder = TowerBuild,
    ):
        self.params = params or ContactParams()
        self.simulation = simulation or SimParams()
        self.builder = builder
        self.judge = BuildParams()
        self.noise = BuildParams(noise_mm=self.params.noise_mm, noise_deg=self.params.noise_deg)

    def parameters(self) -> dict[str, Any]:
        return asdict(self.params)

    # ------------------------------------------------------------------ physics

    def _build(
        self, node: _Node, errors: Sequence[tuple[np.ndarray, Any]] | None = None
    ) -> TowerBuild:
        """A build of ``node``'s tower from the ground up, nominal or with ``errors``."""
        build = self.builder(
            self.noise if errors else self.judge,
            self.simulation,
            nominal=errors is None,
            rest_speed_mm_s=REST_SPEED_MM_S,
        )
        for index, (placement, obj) in enumerate(zip(node.placements, node.objects, strict=True)):
            build.place(placement, obj, None if errors is None else errors[index])
        return build

    def _noisy_builds(self, node: _Node, rng: np.random.Generator) -> list[TowerBuild]:
        """``noise_trials`` builds of ``node``'s tower, each with its own placement errors
        (none for the observed objects: they are where they were seen)."""
        return [
            self._build(node, _observed_exactly(placement_errors(node.count, self.noise, c), node))
            for c in rng.spawn(self.params.noise_trials)
        ]

    @staticmethod
    def _try(build: TowerBuild, placement: Placement, obj: ObjectDef, error=None):
        """Place on ``build`` and go back; the pose it comes to rest at, or None if it falls."""
        mark = build.mark()
        try:
            if not (build.place(placement, obj, error) and build.stands()):
                log.debug(
                    "%s falls%s: %s",
                    obj.id,
                    " in a noisy build" if error is not None else "",
                    [(m.object_id, m.failure) for m in build.result().motions if m.failure],
                )
                return None
            return build.world.pose(build.bodies[-1])
        finally:
            build.rewind(mark)
            build.forget(mark)

    @staticmethod
    def _contacts_below(build: TowerBuild, index: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Where object ``index`` of ``build`` touches what is below it (the objects before it
        and the ground): points (n, 3), normals (n, 3) into it, and the contact's friction
        coefficient."""
        world = build.world
        body = build.bodies[index]
        below = {b.uid for b in build.bodies[:index]} | {world.ground_uid}
        contacts = world.contacts(body)
        # the manifold keeps points up to Bullet's breaking threshold apart: the support is
        # the points within the compliance the geometric rest allows
        keep = np.isin(contacts.body_b, list(below)) & (contacts.distance <= CONTACT_TOL_M)
        under = build.bodies[index - 1].obj.friction if index else world.params.ground_friction
        return (
            contacts.position_on_b[keep],
            contacts.normal_on_b[keep],
            body.obj.friction * under,
        )

    def _check(self, node: _Node, candidate: Candidate, rng: np.random.Generator) -> _Child | None:
        """Build ``candidate`` on ``node``'s nominal tower, then at the pose it rests at, with
        a fresh placement error, on each of the node's noisy builds; None when one falls."""
        assert node.build is not None
        extra = {
            "margin_mm": candidate.margin_m * 1000.0,
            "top_radius_mm": candidate.top_radius_m * 1000.0,
            "orientation": candidate.kind,
            **candidate.extra,
        }
        released = Placement(
            candidate.obj.id,
            candidate.pose,
            -candidate.score,
            candidate.support_area_m2,
            0.0,
            extra,
        )
        rested = self._try(node.build, released, candidate.obj)
        if rested is None:
            return None
        placement = Placement(
            candidate.obj.id, rested, -candidate.score, candidate.support_area_m2, 0.0, extra
        )
        errors = placement_errors(len(node.noisy), self.noise, rng)
        for build, error in zip(node.noisy, errors, strict=True):
            if self._try(build, placement, candidate.obj, error) is None:
                return None
        return _Child(node, candidate, placement, tuple(errors))

    def _stands(
        self,
        placements: Sequence[Placement],
        objects: Sequence[ObjectDef],
        errors: Sequence[tuple[np.ndarray, Any]] | None = None,
    ) -> bool:
        """Does the tower stand when built from the ground up: nominally as verify builds it
        (full times), or with ``errors``, moving on once at rest? Stops at the first fall."""
        with self.builder(
            self.noise if errors else self.judge,
            self.simulation,
            nominal=errors is None,
            rest_speed_mm_s=REST_SPEED_MM_S if errors else 0.0,
        ) as build:
            for index, (placement, obj) in enumerate(zip(placements, objects, strict=True)):
                if not build.place(placement, obj, None if errors is None else errors[index]):
                    return False
            return build.hold() and build.stands()

    def _confirm(self, node: _Node, rng: np.random.Generator) -> tuple[_Node, list[int]]:
        """Drop top stones until the tower stands in 9 of 10 of ``confirm_trials`` noisy builds
        from the ground up (and nominally); the observed objects are never dropped. Returns
        the node kept and the counts dropped at."""
        p = self.params
        dropped: list[int] = []
        placements, objects = list(node.placements), list(node.objects)
        allowed = p.confirm_trials // 10
        while len(placements) > node.observed:
            # the noisy builds first: they move on once at rest, and a tower that falls in
            # them is dropped from without the nominal build's full times
            falls = 0
            for child in rng.spawn(p.confirm_trials):
                errors = _observed_exactly(
                    placement_errors(len(placements), self.noise, child), node
                )
                if not self._stands(placements, objects, errors):
                    falls += 1
                    if falls > allowed:
                        break
            if falls <= allowed and self._stands(placements, objects):
                break
            dropped.append(len(placements))
            placements.pop()
            objects.pop()
        kept = _Node(objects, placements, None, score=node.score, observed=node.observed)
        return kept, dropped

    # ------------------------------------------------------------------ search

    def plan(
        self,
        objects: Sequence[ObjectDef],
        *,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
        observed: Sequence[Observation] = (),
    ) -> PlanResult:
        """Plan a tower of ``objects``. With ``observed`` (objects of ``objects`` already
        placed, bottom first, at their observed world poses) the search starts from that
        tower: each observed object released at its pose, all dynamic, settled; its steps come
        first in the plan (``extra["observed"]``), the confirmation never drops them, and the
        rest of ``objects`` is planned on it."""
        p = self.params
        started = time.perf_counter()
        geometry_rng, check_rng, confirm_rng = rng.spawn(3)
        shapes = {
            obj.id: shape_of(obj, resting=p.resting, random=p.random, yaws=p.yaws, rng=geometry_rng)
            for obj in objects
        }
        root = _root(objects, observed)
        root.build = self._build(root)
        root.noisy = self._noisy_builds(root, check_rng)
        beam = [root]
        best = root
        trace: list[LayerRecord] = []
        layer = 0
        status = Status.NO_VALID_CANDIDATE
        if observed and root.count == len(objects):
            status, beam = Status.ALL_PLACED, []
            root.close()
        try:
            while beam:
                layer_started = time.perf_counter()
                children: list[_Child] = []
                evaluated = screened = checks = 0
                for node in beam:
                    placed = {o.id for o in node.objects}
                    remaining = [shapes[o.id] for o in objects if o.id not in placed]
                    if not remaining:
                        continue
                    tower = self._tower(node, shapes)
                    found, touches = candidates(
                        remaining, tower, per_orientation=p.per_orientation, top_weight=p.top_weight
                    )
                    evaluated += touches
                    screened += len(found)
                    passed = checks_here = 0
                    for candidate in found:
                        if checks_here >= p.finalists:
                            break
                        if not holds_by_friction(candidate):
                            continue
                        checks += 1
                        checks_here += 1
                        child = self._check(node, candidate, check_rng)
                        if progress is not None:
                            progress(
                                ProgressEvent(
                                    layer=layer,
                                    candidates_tried=checks,
                                    candidates_total=p.finalists * len(beam),
                                    best_cost=None,
                                    placed=best.count,
                                )
                            )
                        if child is None:
                            continue
                        children.append(child)
                        passed += 1
                        if passed >= p.beam:
                            break
                children.sort(key=lambda c: -c.candidate.score)
                chosen = children[: p.beam]
                trace.append(
                    LayerRecord(
                        layer=layer,
                        candidates=evaluated,
                        valid=screened,
                        best_cost=-chosen[0].candidate.score if chosen else None,
                        chosen=chosen[0].placement.object_id if chosen else None,
                        seconds=time.perf_counter() - layer_started,
                        extra={"physics_checks": checks, "towers": len(beam)},
                    )
                )
                beam = self._grow(beam, chosen, check_rng)
                layer += 1
                for node in beam:
                    if (node.count, node.score) > (best.count, best.score):
                        best = node
                if beam and all(n.count == len(objects) for n in beam):
                    status = Status.ALL_PLACED
                    break
        finally:
            for node in beam:
                node.close()
        kept, dropped = self._confirm(best, confirm_rng)
        extra: dict[str, Any] = {"confirmation": {"found": best.count, "dropped_at": dropped}}
        if observed:
            extra["observed"] = [o.object_id for o in observed]
        return PlanResult(
            placements=tuple(kept.placements),
            status=Status.NO_VALID_CANDIDATE if dropped else status,
            trace=tuple(trace),
            planning_seconds=time.perf_counter() - started,
            extra=extra,
        )

    def _tower(self, node: _Node, shapes: dict[str, Shape]) -> Tower:
        """The geometric tower of ``node`` as its build has it now (a stone released at its
        target settles again by a millimetre or so: the next is planned on where it is)."""
        build = node.build
        assert build is not None
        poses = [build.world.pose(body) for body in build.bodies]
        contacts = [self._contacts_below(build, k) for k in range(len(build.bodies))]
        return tower_of(node.objects, shapes, poses, contacts)

    def _grow(
        self, beam: list[_Node], chosen: list[_Child], rng: np.random.Generator
    ) -> list[_Node]:
        """The next layer's nodes: each parent's builds go on with its first chosen child (the
        noisy ones with the errors its check drew); another child gets builds of its own."""
        used: set[int] = set()
        grown: list[_Node] = []
        for child in chosen:
            parent = child.parent
            node = _Node(
                objects=[*parent.objects, child.candidate.obj],
                placements=[*parent.placements, child.placement],
                build=None,
                score=parent.score + child.candidate.score,
                observed=parent.observed,
            )
            if id(parent) not in used:
                used.add(id(parent))
                node.build, node.noisy = parent.build, parent.noisy
                parent.build, parent.noisy = None, []
                node.build.place(child.placement, child.candidate.obj)
                for build, error in zip(node.noisy, child.errors, strict=True):
                    build.place(child.placement, child.candidate.obj, error)
            else:
                node.build = self._build(node)
                node.noisy = self._noisy_builds(node, rng)
            grown.append(node)
        for parent in beam:
            parent.close()
        return grown


def _root(objects: Sequence[ObjectDef], observed: Sequence[Observation]) -> _Node:
    """The search's first node: the observed tower (empty when nothing is observed)."""
    by_id = {obj.id: obj for obj in objects}
    ids = [o.object_id for o in observed]
    unknown = [i for i in ids if i not in by_id]
    if unknown:
        raise ParameterError(
            f"observed object(s) {', '.join(unknown)} are not among the objects to plan with"
        )
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise ParameterError(f"object(s) {', '.join(twice)} observed twice")
    placements = [
        Placement(o.object_id, o.pose, 0.0, 0.0, 0.0, {"observed": True}) for o in observed
    ]
    return _Node([by_id[o.object_id] for o in observed], placements, None, observed=len(observed))


def _observed_exactly(errors: list, node: _Node) -> list:
    """``errors`` with none for ``node``'s observed objects (they are where they were seen)."""
    return [None] * node.observed + errors[node.observed :]


def make(*, simulation: SimParams | None = None, **parameters: Any) -> ContactPlanner:
    """The registry's factory for ``contact``."""
    return ContactPlanner(ContactParams(**parameters), simulation=simulation)


__all__ = ["ContactParams", "ContactPlanner", "make"]
