"""The ``contact`` planner's confirmations: does a tower stand under placement errors?

A tower is confirmed in ``confirm_trials`` noisy builds. Build ``i`` of every tower the search
confirms is one build that the search keeps alive (common random numbers): each stone's
placement error is drawn for its build, height and id, so towers that share their lower stones
share those stones' errors and their settled state, and a new tower on them is built by placing
only its own stones on that state, each judged once the tower is at rest after its release
(:class:`SharedBuild`). A noisy build of a tower is one of
every tower under it too (the stones below stood until the one that fell was released), and a
tower **holds** only while it, and every tower under it, has fallen in no more than one in ten
of its builds.

The search confirms many towers and keeps the tallest that held, which is the likeliest of them
to have passed by luck, on errors shared with the towers under it; so the plan
(:meth:`Confirmations.best`) must hold again after ``confirm_trials`` builds more of its own,
each from the ground up with fresh errors, and stand when built nominally as ``stackplan
verify`` builds it (full settling times). Only the plan needs that nominal build: the search
stands on towers whose nominal builds stood (cut short at rest), and one that stood so but
falls with verify's full times is rare, so the towers the search confirms are not built so (but
for a tower of every stone, which ends the search when it stands so).

A tower is named by its objects' ids, bottom first: in the search each is one path.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.build import BuildMark, BuildParams, TowerBuild, placement_errors
from stackplan.planfile import Placement


def plan_builds(trials: int) -> int:
    """The noisy builds the plan stands in (9 in 10 of them) with ``trials`` a confirmation:
    its own confirmation and as many again once chosen (:meth:`Confirmations.best`)."""
    return 2 * trials


#: ``standing(placements, objects, errors)``: how many of the tower's objects, from the bottom,
#: stood when it was built from the ground up, nominally (``errors`` None) or with ``errors``.
Standing = Callable[[Sequence[Placement], Sequence[ObjectDef], Sequence[Any] | None], int]


@dataclass
class Tally:
    """A tower's noisy builds so far, and the falls among them."""

    builds: int = 0
    falls: int = 0

    @property
    def fall_rate(self) -> float:
        return self.falls / self.builds if self.builds else 0.0


#: ``noisy()``: a new noisy build (``TowerBuild`` with the confirmations' placement errors,
#: moving on once at rest) for a :class:`SharedBuild` to keep alive.
NoisyBuild = Callable[[], TowerBuild]


class SharedBuild:
    """Build ``index`` of every tower the search confirms, kept alive on the last tower built.

    The placement error of a stone is drawn for (``seed``, ``index``, its height in the tower,
    its id), never from the stones above it, so the state of the stones a new tower shares with
    the one built is reused as it stands (rewound to, :meth:`TowerBuild.rewind`), and only the
    new tower's own stones are placed on it."""

    def __init__(self, build: TowerBuild, *, index: int, seed: int, noise: BuildParams):
        self.build, self.index, self.seed, self.noise = build, index, seed, noise
        self.keys: list[str] = []  # the objects placed, bottom first
        self.marks: list[BuildMark] = []  # the state before each of them was placed

    def error(self, height: int, object_id: str) -> tuple[np.ndarray, Any]:
        """The placement error of ``object_id`` placed ``height`` objects up in this build."""
        rng = np.random.default_rng([self.seed, self.index, height, zlib.crc32(object_id.encode())])
        return placement_errors(1, self.noise, rng)[0]

    def standing(
        self, placements: Sequence[Placement], objects: Sequence[ObjectDef], *, observed: int
    ) -> int:
        """How many of the tower's objects, from the bottom, stood in this build (as
        :data:`Standing`): its objects above the shared ones placed with their errors (none
        for the first ``observed``), each judged once the tower is at rest after its release,
        without the hold of a build from the ground up (a tower on this one is placed on it
        as it stands then); the build is left on the tower's last object that stood."""
        key = _key(placements)
        shared = 0
        while shared < min(len(key), len(self.keys)) and self.keys[shared] == key[shared]:
            shared += 1
        self._rewind(shared)
        build = self.build
        for height in range(shared, len(key)):
            self.marks.append(build.mark())
            self.keys.append(key[height])
            error = None if height < observed else self.error(height, key[height])
            if not build.place(placements[height], objects[height], error):
                self._rewind(height)
                return height
        return len(key) if build.stands() else len(key) - 1

    def _rewind(self, count: int) -> None:
        """Back to the state with the first ``count`` objects placed."""
        if count < len(self.keys):
            self.build.rewind(self.marks[count])
            for mark in self.marks[count:]:
                self.build.forget(mark)
            del self.keys[count:], self.marks[count:]

    def close(self) -> None:
        self.build.close()


@dataclass
class Confirmations:
    """Every confirmation of one plan's search, and what its builds found.

    ``observed`` objects at the bottom of every tower (a replan's observed tower) get no
    placement error and are never dropped: only the towers above them are counted."""

    trials: int  # confirm_trials
    noise: BuildParams  # the placement errors
    standing: Standing  # builds from the ground up: the plan's own and its nominal build
    noisy: NoisyBuild  # the shared builds' (SharedBuild)
    rng: np.random.Generator
    observed: int = 0
    tallies: dict[tuple[str, ...], Tally] = field(default_factory=dict)
    nominal: dict[tuple[str, ...], bool] = field(default_factory=dict)  # stood nominally
    held: dict[tuple[str, ...], list[Placement]] = field(default_factory=dict)
    # per tower, the shared builds it has been counted in: whether it stood in each
    shared: dict[tuple[str, ...], dict[int, bool]] = field(default_factory=dict)
    builds: list[SharedBuild] = field(default_factory=list)
    seed: int = field(init=False)  # the shared builds' placement errors, drawn from ``rng``

    def __post_init__(self) -> None:
        self.seed = int(self.rng.integers(2**62))

    @property
    def tallest(self) -> int:
        """Objects in the tallest tower that has held so far (the observed ones when none)."""
        return max((len(key) for key in self.held), default=self.observed)

    def holds(self, placements: Sequence[Placement], objects: Sequence[ObjectDef]) -> bool:
        """Do the tower and every tower under it stand in at least 9 of 10 of their noisy
        builds so far? Its noisy builds are topped up to ``trials`` first (:meth:`confirm`);
        a tower that holds is remembered for :meth:`best`."""
        key = _key(placements)
        if not self.confirm(placements, objects) or not all(
            self.passes(key[:k]) for k in range(self.observed + 1, len(key))
        ):
            return False
        self.held.setdefault(key, list(placements))
        return True

    def stands_nominally(
        self, placements: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> bool:
        """Does the tower stand when built nominally as verify builds it (built once)?"""
        key = _key(placements)
        if key not in self.nominal:
            self.nominal[key] = self.standing(placements, objects, None) == len(placements)
        return self.nominal[key]

    def confirm(
        self, placements: Sequence[Placement], objects: Sequence[ObjectDef], *, builds: int = 0
    ) -> bool:
        """Count the tower in its ``trials`` shared builds, then build it from the ground up
        with fresh placement errors until it has ``builds`` (default ``trials``) noisy builds,
        stopping once it has fallen in more than one in ten of them; count each build for it
        and every tower under it. Whether it stands in 9 of 10 of its builds."""
        key = _key(placements)
        wanted = builds or self.trials
        for index in range(self.trials):
            if self.tallies.get(key, Tally()).falls > wanted // 10:
                break
            if index not in self.shared.get(key, {}):
                self._count(key, self._shared_standing(index, placements, objects), index)
        tally = self.tallies.get(key, Tally())
        if tally.builds < wanted and tally.falls <= wanted // 10:
            for child in self.rng.spawn(wanted - tally.builds):
                errors = placement_errors(len(placements), self.noise, child)
                errors[: self.observed] = [None] * self.observed  # where they were seen
                self._count(key, self.standing(placements, objects, errors))
                if self.tallies[key].falls > wanted // 10:
                    break
        return self.passes(key)

    def _shared_standing(
        self, index: int, placements: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> int:
        """The tower's objects that stood in shared build ``index``: known without building
        when a tower under it fell there."""
        key = _key(placements)
        for k in range(self.observed + 1, len(key)):
            if self.shared.get(key[:k], {}).get(index) is False:
                return k - 1
        while len(self.builds) <= index:
            self.builds.append(
                SharedBuild(self.noisy(), index=len(self.builds), seed=self.seed, noise=self.noise)
            )
        return self.builds[index].standing(placements, objects, observed=self.observed)

    def _count(self, key: tuple[str, ...], stood: int, shared: int | None = None) -> None:
        """Count a build in which the first ``stood`` objects of tower ``key`` stood, for it
        and every tower under it (shared build ``shared`` once per tower)."""
        for k in range(self.observed + 1, len(key) + 1):
            if shared is not None:
                seen = self.shared.setdefault(key[:k], {})
                if shared in seen:
                    continue
                seen[shared] = stood >= k
            below = self.tallies.setdefault(key[:k], Tally())
            below.builds += 1
            below.falls += stood < k

    def close(self) -> None:
        """Close the shared builds' worlds."""
        for build in self.builds:
            build.close()
        self.builds.clear()

    def passes(self, key: tuple[str, ...]) -> bool:
        """Has the tower ``key`` at least ``trials`` noisy builds, with falls in no more than
        one in ten of them?"""
        tally = self.tallies.get(key, Tally())
        return tally.builds >= self.trials and tally.falls <= tally.builds // 10

    def best(self, objects: Mapping[str, ObjectDef]) -> list[Placement]:
        """The plan: of the towers that held, and the towers under them, the tallest (the least
        often fallen of those as tall) that still holds on every build made, and after
        ``trials`` more of its own, and stands nominally (:meth:`stands_nominally`). Empty when
        none does."""
        towers: dict[tuple[str, ...], list[Placement]] = {}
        for key, placements in self.held.items():
            for count in range(self.observed + 1, len(key) + 1):
                towers.setdefault(key[:count], placements[:count])
        ranked = sorted(
            towers.items(),
            key=lambda item: (len(item[0]), -self.tallies.get(item[0], Tally()).fall_rate),
            reverse=True,
        )
        for key, placements in ranked:
            stones = [objects[i] for i in key]
            if not self.holds(placements, stones):
                continue
            self.confirm(placements, stones, builds=plan_builds(self.trials))
            if self.holds(placements, stones) and self.stands_nominally(placements, stones):
                return list(placements)
        return []


def _key(placements: Sequence[Placement]) -> tuple[str, ...]:
    return tuple(p.object_id for p in placements)


__all__ = ["Confirmations", "SharedBuild", "Tally", "plan_builds"]
