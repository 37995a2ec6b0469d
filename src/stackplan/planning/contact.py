"""The ``contact`` planner: placements found on the tower's actual top, screened by statics,
checked in physics only for the finalists, with a depth-first search over the order.

1. **Candidates from geometry** (:mod:`~stackplan.planning.placement`): every remaining object,
   in its ``resting`` most probable resting poses on a plane, each at ``yaws`` yaws, is lowered
   onto the tower's top height map at every offset of a lattice over the top stone; at the
   ``per_orientation`` offsets with the best support it is settled on its contacts by a small
   tilt and screened by statics (centre of mass inside the contact polygon of its own contacts
   and of every interface below, forces inside the friction cones).
2. **Ranking**: the statics margin, the least of the candidate's own, of every interface below
   and of the margin the centre of the flat top it leaves would give the stones to come. The
   first ``3 * finalists`` of them whose contact forces fit inside the friction cones (for the
   stone and for every stone below under the added load) are ranked again by their rocking
   barrier, highest first: how far the centre of mass must rise for the stone to tilt 9
   degrees about it, or for any stone below, with all it then carries, to tilt as far about
   its contacts (:func:`~stackplan.planning.placement.rises`). A stone on a rounded contact
   passes the statics screen but rolls away under a placement error of a degree or two; on
   the real stones that barrier tells the candidates that stand under placement errors from
   those that do not, where the statics margin does not.
3. **Physics for finalists**: down that ranking, up to ``finalists`` candidates are built into
   the tower as ``stackplan verify`` builds one (every object dynamic, released at its target
   and left to settle). One that stands is placed: the pose it came to rest at becomes its
   target.
4. **A depth-first search over the order**: the search climbs with the first finalist that
   stands. Where no finalist stands (a dead end), the tower is **confirmed** in
   ``confirm_trials`` builds with placement errors (``noise_mm``, ``noise_deg``), and while
   it, or any tower under it, falls in more than one in ten of its noisy builds, its top stone
   is dropped. Those builds are shared by the towers that share their lower stones (common
   random numbers, :mod:`~stackplan.planning.confirmation`): a tower on stones already built
   places only its own stones, with errors drawn for the build, the height and the stone. The
   search then goes back to the tower that held (a taller one would stand on one that falls),
   or one stone down when the whole tower did, and goes on with the next finalist of a stone
   not yet tried there, until ``expansions`` towers have had their candidates made.
5. **The plan** is the tallest tower that held (the least often fallen of those as tall)
   that still holds on every build the search made, and after ``confirm_trials`` builds more
   of its own, from the ground up with fresh errors (of the many towers confirmed, the one
   chosen is the likeliest to have passed by luck), and that stands when built as verify
   builds it (full times). So a plan stands in verify's nominal build by construction.

**From an observed tower** (``observed``, for ``stackplan replan`` and closed-loop execution):
the search's first node is that tower, each observed object released at its observed pose
(all dynamic) and settled; the observed objects get no placement error in the confirmation's
builds, which never drop them, and the plan's first steps are theirs.

The search's builds move on once the tower is at rest (``REST_SPEED_MM_S``) and give a stone
at most ``SEARCH_SETTLE_S`` to come to rest; the plan's own builds give each stone verify's
settling time, and only its nominal build runs verify's full times.
"""

from __future__ import annotations

import dataclasses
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
from stackplan.physics.build import BuildParams, TowerBuild
from stackplan.physics.world import SimParams
from stackplan.planfile import LayerRecord, Placement, Status
from stackplan.planning.base import PlanResult, ProgressCallback, ProgressEvent
from stackplan.planning.confirmation import Confirmations
from stackplan.planning.placement import (
    CONTACT_TOL_M,
    RANKED_PER_FINALIST,
    Candidate,
    Shape,
    Tower,
    candidates,
    rocking_ranked,
    shape_of,
    tower_of,
)

log = logging.getLogger(__name__)

#: The search's builds move on once every object is slower than this (mm/s); the plan's
#: nominal build runs verify's full times.
REST_SPEED_MM_S = 5.0
#: The search's builds give each stone at most this long to come to rest (verify's
#: ``settle_s`` is 1 s), then judge it where it is. A stone not at rest by then is nearly
#: always rocking in place on a rounded contact, which the engine (no rolling resistance)
#: keeps up for seconds; on the benchmark's real stones this gives about the same plans in
#: four fifths of the time.
SEARCH_SETTLE_S = 0.5

#: The judge the search builds its checks with: ``builder(params, simulation, nominal=...,
#: rest_speed_mm_s=...)`` gives a :class:`~stackplan.physics.build.TowerBuild` (or anything that
#: places, holds and says whether it stands as one does).
Builder = Callable[..., TowerBuild]


@dataclass(frozen=True)
class ContactParams:
    """Parameters of the ``contact`` planner: the candidates it makes per object, the finalists
    it checks in physics, the placement errors the confirmations meet, and the search's
    budget (the steps are in the module docstring)."""

    resting: int = field(default=4, metadata={"help": "resting poses tried per object"})
    yaws: int = field(default=6, metadata={"help": "yaws tried per orientation"})
    per_orientation: int = field(
        default=2, metadata={"help": "offsets settled and screened per orientation"}
    )
    finalists: int = field(default=15, metadata={"help": "candidates checked in physics per tower"})
    noise_mm: float = field(
        default=2.0, metadata={"help": "placement error of the confirmations, mm"}
    )
    noise_deg: float = field(
        default=2.0, metadata={"help": "placement error of the confirmations, degrees"}
    )
    expansions: int = field(
        default=18, metadata={"help": "towers the search makes candidates on, per plan"}
    )
    confirm_trials: int = field(
        default=10, metadata={"help": "noisy builds of a confirmation (0: none)"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("confirm_trials",))
        paramcheck.integers(
            self, ("resting", "yaws", "per_orientation", "finalists", "expansions"), minimum=1
        )
        paramcheck.numbers(self, ("noise_mm", "noise_deg"))
        paramcheck.typed(self)


@dataclass
class _Node:
    """The tower the search stands on, with its nominal build kept alive."""

    objects: list[ObjectDef]
    placements: list[Placement]
    build: TowerBuild | None
    observed: int = 0  # the first placements are an observed tower: no errors, never dropped

    @property
    def count(self) -> int:
        return len(self.placements)

    def close(self) -> None:
        if self.build is not None:
            self.build.close()
        self.build = None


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
        # the plan's own builds, nominal and noisy, with verify's times
        self.judge = BuildParams()
        self.noise = BuildParams(noise_mm=self.params.noise_mm, noise_deg=self.params.noise_deg)
        # the search's
        self.search_judge = dataclasses.replace(self.judge, settle_s=SEARCH_SETTLE_S)
        self.search_noise = dataclasses.replace(self.noise, settle_s=SEARCH_SETTLE_S)

    def parameters(self) -> dict[str, Any]:
        return asdict(self.params)

    # ------------------------------------------------------------------ physics

    def _build(self, node: _Node) -> TowerBuild:
        """A nominal build of ``node``'s tower from the ground up, moving on once at rest."""
        build = self.builder(
            self.search_judge, self.simulation, nominal=True, rest_speed_mm_s=REST_SPEED_MM_S
        )
        for placement, obj in zip(node.placements, node.objects, strict=True):
            build.place(placement, obj)
        return build

    @staticmethod
    def _try(build: TowerBuild, placement: Placement, obj: ObjectDef):
        """Place on ``build`` and go back; the pose it comes to rest at, or None if it falls."""
        mark = build.mark()
        try:
            if not (build.place(placement, obj) and build.stands()):
                log.debug(
                    "%s falls: %s",
                    obj.id,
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

    def _check(self, node: _Node, candidate: Candidate) -> Placement | None:
        """Build ``candidate`` on ``node``'s tower: the placement at the pose it comes to rest
        at, or None when it falls."""
        assert node.build is not None
        extra = {"margin_mm": candidate.margin_m * 1000.0, **candidate.extra}
        score, area = -candidate.score, candidate.support_area_m2
        released = Placement(candidate.obj.id, candidate.pose, score, area, 0.0, extra)
        rested = self._try(node.build, released, candidate.obj)
        if rested is None:
            return None
        return Placement(candidate.obj.id, rested, score, area, 0.0, extra)

    def _noisy(self) -> TowerBuild:
        """A new build with the confirmations' placement errors, moving on once at rest."""
        return self.builder(
            self.search_noise, self.simulation, nominal=False, rest_speed_mm_s=REST_SPEED_MM_S
        )

    def _standing(
        self,
        placements: Sequence[Placement],
        objects: Sequence[ObjectDef],
        errors: Sequence[tuple[np.ndarray, Any]] | None = None,
    ) -> int:
        """How many of the tower's objects, from the bottom, stood when it was built from the
        ground up: nominally as verify builds it (full times), or with ``errors``, moving on
        once at rest. The build stops at the first fall: the objects placed before the release
        (or the final hold) that saw it had stood."""
        with self.builder(
            self.noise if errors else self.judge,
            self.simulation,
            nominal=errors is None,
            rest_speed_mm_s=REST_SPEED_MM_S if errors else 0.0,
        ) as build:
            for index, (placement, obj) in enumerate(zip(placements, objects, strict=True)):
                if not build.place(placement, obj, None if errors is None else errors[index]):
                    return index
            return len(placements) if build.hold() and build.stands() else len(placements) - 1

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
        geometry_rng, confirm_rng = rng.spawn(2)
        shapes = {
            obj.id: shape_of(obj, resting=p.resting, yaws=p.yaws, rng=geometry_rng)
            for obj in objects
        }
        node = _root(objects, observed)
        search = _Search(
            objects=list(objects),
            shapes=shapes,
            confirmations=Confirmations(
                p.confirm_trials,
                self.noise,
                self._standing,
                self._noisy,
                confirm_rng,
                observed=node.count,
            ),
            progress=progress,
        )
        node.build = self._build(node)
        by_id = {obj.id: obj for obj in objects}
        try:
            self._explore(node, search)
            node.close()  # the search's world is done with: free it before the plan's builds
            # the observed tower when no tower the search confirmed holds on all its builds
            best_placements = search.confirmations.best(by_id) or list(node.placements)
        finally:
            node.close()
            search.confirmations.close()
        extra: dict[str, Any] = {
            "search": {
                "expansions": search.expansions,
                "physics_checks": search.checks,
                "dead_ends": search.dead_ends,
                "deepest": search.deepest,
            }
        }
        if observed:
            extra["observed"] = [o.object_id for o in observed]
        if len(best_placements) == len(objects):
            status = Status.ALL_PLACED
        elif search.expansions >= p.expansions:
            status = Status.LIMIT_REACHED
        else:
            status = Status.NO_VALID_CANDIDATE
        return PlanResult(
            placements=tuple(best_placements),
            status=status,
            trace=tuple(r for r in search.trace if r is not None),
            planning_seconds=time.perf_counter() - started,
            extra=extra,
        )

    def _explore(self, node: _Node, search: _Search) -> int:
        """Grow ``node``'s tower depth first, down the ranking of its candidates, and come back
        to it as it was. Returns the count of the tower the search goes back to: one less
        than ``node``'s, or fewer when a confirmation found that a lower tower falls."""
        p = self.params
        count = node.count
        search.deepest = max(search.deepest, count)
        if count == len(search.objects) or search.expansions >= p.expansions:
            return self._dead_end(node, search)
        expanded = time.perf_counter()
        search.expansions += 1
        record = len(search.trace)  # the trace lists the towers in the order they were expanded
        search.trace.append(None)
        placed = {o.id for o in node.objects}
        remaining = [search.shapes[o.id] for o in search.objects if o.id not in placed]
        tower = self._tower(node, search.shapes)
        found, touches = candidates(remaining, tower, per_orientation=p.per_orientation)
        finalists = rocking_ranked(found, search.shapes, tower, RANKED_PER_FINALIST * p.finalists)
        chosen: Candidate | None = None
        checks = passed = 0
        back = count - 1
        above = 0.0  # seconds spent on the towers above this one
        explored: set[str] = set()  # the stones whose towers on this one have been searched
        for candidate in finalists:
            if checks >= p.finalists or search.done:
                break
            if candidate.obj.id in explored:
                continue
            checks += 1
            search.checks += 1
            placement = self._check(node, candidate)
            if search.progress is not None:
                search.progress(
                    ProgressEvent(
                        layer=count,
                        candidates_tried=search.expansions,
                        candidates_total=p.expansions,
                        best_cost=None,
                        placed=search.confirmations.tallest,
                    )
                )
            if placement is None:
                continue
            passed += 1
            chosen = chosen or candidate
            explored.add(candidate.obj.id)
            mark = self._descend(node, candidate.obj, placement)
            climbed = time.perf_counter()
            returned_to = self._explore(node, search)
            above += time.perf_counter() - climbed
            self._ascend(node, mark)
            if returned_to < count:
                back = returned_to
                break
        if passed == 0 and not search.done:
            back = self._dead_end(node, search)
        search.trace[record] = LayerRecord(
            layer=count,
            candidates=touches,
            valid=len(found),
            best_cost=None if chosen is None else -chosen.score,
            chosen=None if chosen is None else chosen.obj.id,
            seconds=time.perf_counter() - expanded - above,
            extra={"physics_checks": checks, "passed": passed},
        )
        return back

    def _dead_end(self, node: _Node, search: _Search) -> int:
        """``node``'s tower goes no higher: confirm it, dropping its top stones down to a
        tower that holds (:meth:`Confirmations.holds`). Returns the count of the tower to go
        back to: the one that holds (any tower on a taller one would stand on a tower that
        falls), or one stone down when the whole tower held. A tower of every stone that
        holds, and stands built as verify builds it, ends the search: it is the plan."""
        search.dead_ends += 1
        if search.expansions >= self.params.expansions:
            search.done = True
        count = node.count
        confirmations = search.confirmations
        while count > node.observed and not confirmations.holds(
            node.placements[:count], node.objects[:count]
        ):
            count -= 1
        if count == len(search.objects) and confirmations.stands_nominally(
            node.placements, node.objects
        ):
            search.done = True
        return count if count < node.count else count - 1

    @staticmethod
    def _descend(node: _Node, obj: ObjectDef, placement: Placement):
        """Place ``obj`` at ``placement`` on ``node``'s tower; the mark to :meth:`_ascend` with."""
        assert node.build is not None
        mark = node.build.mark()
        node.build.place(placement, obj)
        node.objects.append(obj)
        node.placements.append(placement)
        return mark

    @staticmethod
    def _ascend(node: _Node, mark) -> None:
        """Take ``node``'s top object away again, its build back to ``mark``."""
        assert node.build is not None
        node.build.rewind(mark)
        node.build.forget(mark)
        node.objects.pop()
        node.placements.pop()

    def _tower(self, node: _Node, shapes: dict[str, Shape]) -> Tower:
        """The geometric tower of ``node`` as its build has it now (a stone released at its
        target settles again by a millimetre or so: the next is planned on where it is)."""
        build = node.build
        assert build is not None
        poses = [build.world.pose(body) for body in build.bodies]
        contacts = [self._contacts_below(build, k) for k in range(len(build.bodies))]
        return tower_of(node.objects, shapes, poses, contacts)


@dataclass
class _Search:
    """The state of one plan's depth-first search."""

    objects: list[ObjectDef]
    shapes: dict[str, Shape]
    confirmations: Confirmations
    progress: ProgressCallback | None
    expansions: int = 0
    checks: int = 0
    dead_ends: int = 0
    deepest: int = 0
    done: bool = False
    trace: list[LayerRecord | None] = field(default_factory=list)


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


def make(*, simulation: SimParams | None = None, **parameters: Any) -> ContactPlanner:
    """The registry's factory for ``contact``."""
    return ContactPlanner(ContactParams(**parameters), simulation=simulation)


__all__ = ["ContactParams", "ContactPlanner", "make"]
