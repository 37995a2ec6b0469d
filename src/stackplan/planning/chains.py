"""Builds of a planner's tower kept alive, so that a check of a new top builds only the top.

The ``verified`` planner judges every candidate by building the whole tower the way
``stackplan verify`` builds a plan: each object placed at its target (plus a placement error
in a noisy build) and left to settle, the lowest first. From the ground up, a check of the
9th stone places 9 stones, and the checks of a plan cost the square of its height. A check's
builds differ from builds of the tower below only in the last object, so
:class:`TowerChains` keeps a :class:`~stackplan.verify.TowerBuild` of the tower placed so far
for each of them (one nominal build that moves on at rest, and ``slots`` noisy ones), marks
its state after every object, and builds a candidate by placing it on that state and
holding: one object instead of the whole tower.

What that changes, against builds from the ground up:

- **The lower tower's placement errors are drawn once per chain**, when the chain is built,
  not once per check. Every candidate of a layer, and every layer above, stands on the same
  ``slots`` noisy instances of the lower tower, so the towers found fit those instances
  somewhat better than placement errors in general (``docs/planners.md`` has what that costs
  in robustness on the benchmark's slabs). A chain whose build of a placed object fell (a
  tower may pass with a fall or two) is built again from the ground up, with new errors, when
  it is next needed; if that build falls :data:`REBUILD_TRIES` times, its checks build the
  whole tower from the ground up until the tower changes.
- **A continued build starts from a restored state**, and pybullet's ``restoreState`` does
  not restore every cache of the engine: it ends within about a millimetre of the build from
  the ground up, not bit for bit. So the build that a plan promises to pass, verify's
  nominal build with its full times, is not kept: the planner builds it from the ground up.
- **The lower objects' targets stay as they were placed**: a planner that re-targets a tower
  to where it rests re-targets the new top only.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planning.base import Placement
from stackplan.verify import (
    BuildMark,
    TowerBuild,
    VerifyParams,
    count_falls,
    placement_errors,
    settled_poses,
)

log = logging.getLogger(__name__)

#: Ground-up builds of a chain's lower tower tried (new errors each) before a check of that
#: chain falls back to a build of the whole tower from the ground up.
REBUILD_TRIES = 3


@dataclass
class _Chain:
    """One kind of build of the tower placed so far: ``build`` holds it, ``marks[c]`` is its
    state with ``c`` objects placed and settled, ``pending`` the state after the top of the
    last tower checked on it settled (when that tower stood), ``buildable`` False when its lower
    tower could not be built (the checks build from the ground up until the tower changes)."""

    params: VerifyParams
    rest_speed_mm_s: float
    build: TowerBuild | None = None
    marks: list[BuildMark] = field(default_factory=list)
    pending: BuildMark | None = None
    dirty: bool = False  # the build has moved on from marks[-1]
    buildable: bool = True

    def discard(self) -> None:
        if self.build is not None:
            self.build.close()
        self.build, self.marks, self.pending, self.dirty = None, [], None, False

    def drop_pending(self) -> None:
        if self.pending is not None and self.build is not None:
            self.build.forget(self.pending)
        self.pending = None


class TowerChains:
    """Kept builds of a tower that grows by one object at a time (see the module docstring).

    ``tower`` is the tower placed so far (:meth:`commit` adds a checked tower, :meth:`pop`
    takes its top off). A check is a tower of ``tower`` plus one object; :meth:`begin` starts
    one, and the builds made for it are the ones :meth:`commit` keeps. ``placed`` counts the
    objects placed in all builds, ``fallbacks`` the checks built from the ground up because
    a chain's lower tower kept falling.
    """

    def __init__(
        self,
        *,
        nominal: VerifyParams,
        noisy: VerifyParams,
        simulation: SimParams,
        rest_speed_mm_s: float,
        slots: int,
        rng: np.random.Generator,
    ) -> None:
        self.nominal, self.noisy, self.simulation = nominal, noisy, simulation
        self.rest_speed_mm_s, self.rng = rest_speed_mm_s, rng
        self.tower: tuple[Placement, ...] = ()
        self.objects: tuple[ObjectDef, ...] = ()
        self.resting = _Chain(nominal, rest_speed_mm_s)
        self.chains = [_Chain(noisy, rest_speed_mm_s) for _ in range(slots)]
        self.placed = 0
        self.fallbacks = 0

    def close(self) -> None:
        for chain in self.all():
            chain.discard()

    def all(self) -> list[_Chain]:
        return [self.resting, *self.chains]

    def follows(self, tower: Sequence[Placement]) -> bool:
        """Is ``tower`` the tower placed so far with one object on top?"""
        return len(tower) == len(self.tower) + 1 and all(
            a is b for a, b in zip(tower, self.tower, strict=False)
        )

    def begin(self) -> None:
        """A new check: the builds of the last one are not kept."""
        for chain in self.all():
            chain.drop_pending()

    def commit(self, tower: tuple[Placement, ...], objects: Sequence[ObjectDef]) -> None:
        """``tower``, the last one checked, is placed: every chain whose build of it stood keeps
        that build; the others are built again when next needed."""
        for chain in self.all():
            if chain.pending is not None and chain.build is not None:
                mark, chain.pending = chain.pending, None
                chain.build.rewind(mark)
                chain.marks.append(mark)
                chain.dirty = False
            else:
                chain.discard()
            chain.buildable = True
        self.tower, self.objects = tuple(tower), tuple(objects)

    def pop(self) -> None:
        """The top of the tower is taken off (a search going back a layer)."""
        self.begin()
        for chain in self.all():
            if chain.build is not None and len(chain.marks) == len(self.tower) + 1:
                chain.build.forget(chain.marks.pop())
                chain.build.rewind(chain.marks[-1])
                chain.dirty = False
            else:
                chain.discard()
            chain.buildable = True
        self.tower, self.objects = self.tower[:-1], self.objects[:-1]

    def ground_up(self, chain: _Chain, rng: np.random.Generator | None) -> bool:
        """Build the tower placed so far on ``chain`` from the ground up (errors from ``rng``
        for a noisy chain), marking the state after every object; whether it stood."""
        chain.discard()
        tower = self.tower
        errors = placement_errors(len(tower), self.noisy, rng) if rng is not None else None
        build = TowerBuild(
            chain.params,
            self.simulation,
            nominal=rng is None,
            rest_speed_mm_s=chain.rest_speed_mm_s,
        )
        chain.build, chain.marks = build, [build.mark()]
        for index, (placement, obj) in enumerate(zip(tower, self.objects, strict=True)):
            self.placed += 1
            if not build.place(placement, obj, None if errors is None else errors[index]):
                chain.discard()
                return False
            chain.marks.append(build.mark())
        return True

    def ready(self, chain: _Chain, rng: np.random.Generator | None) -> bool:
        """Make ``chain`` hold the tower placed so far (built from the ground up when it does
        not, with errors from ``rng`` for a noisy chain); False when that build keeps falling."""
        if chain.build is not None and len(chain.marks) == len(self.tower) + 1:
            chain.drop_pending()
            if chain.dirty:
                chain.build.rewind(chain.marks[-1])
                chain.dirty = False
            return True
        if chain.buildable:
            for _ in range(REBUILD_TRIES if rng is not None else 1):
                if self.ground_up(chain, rng):
                    return True
            log.info("a chain's lower tower of %d keeps falling", len(self.tower))
        chain.buildable = False
        return False

    def check(
        self,
        chain: _Chain,
        tower: Sequence[Placement],
        objects: Sequence[ObjectDef],
        rng: np.random.Generator | None,
    ) -> tuple[Pose, ...] | None:
        """Build ``tower`` (the tower so far and one object) on ``chain``: the final poses if
        it stands, else ``None``."""
        params, rest = chain.params, chain.rest_speed_mm_s
        if not self.follows(tower) or not self.ready(chain, rng):
            self.fallbacks += 1
            self.placed += len(tower)
            errors = None if rng is None else placement_errors(len(tower), self.noisy, rng)
            return settled_poses(
                tower, objects, params, self.simulation, errors=errors, rest_speed_mm_s=rest
            )
        build = chain.build
        assert build is not None
        error = placement_errors(1, self.noisy, rng)[0] if rng is not None else None
        chain.dirty = True
        self.placed += 1
        if not build.place(tower[-1], objects[-1], error):
            return None
        mark = build.mark()
        if not build.hold():
            build.forget(mark)
            return None
        chain.pending = mark
        return build.result().poses

    def settled(
        self, tower: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> tuple[Pose, ...] | None:
        """Where every object of ``tower`` rests in a nominal build that moves on at rest
        (continued on the nominal chain), or ``None`` when it does not stand (as
        :func:`~stackplan.verify.settled_poses`)."""
        return self.check(self.resting, tower, objects, None)

    def noisy_falls(
        self,
        tower: Sequence[Placement],
        objects: Sequence[ObjectDef],
        *,
        trials: int,
        allowed: int,
        first: int = 0,
    ) -> int | None:
        """In how many of the noisy chains ``first`` to ``first + trials`` ``tower`` falls,
        or ``None`` as soon as that is more than ``allowed``."""
        chains = self.chains[first : first + trials]
        builds = zip(chains, self.rng.spawn(trials), strict=True)
        return count_falls(
            (self.check(chain, tower, objects, child) is not None for chain, child in builds),
            allowed,
        )
