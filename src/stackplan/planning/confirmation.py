"""The ``contact`` planner's confirmations: does a tower stand under placement errors?

A tower is confirmed by building it from the ground up ``confirm_trials`` times with placement
errors. A noisy build of a tower is one of every tower under it too (the stones below stood
until the one that fell was released), so each tower's builds and falls are counted over the
whole search, and a tower **holds** only while it, and every tower under it, has fallen in no
more than one in ten of its builds. A lower tower that passed its own confirmation by luck is
found out by the builds of the towers on it.

The search confirms many towers and keeps the tallest that held, which is the likeliest of them
to have passed by luck; so the plan (:meth:`Confirmations.best`) must hold again after
``confirm_trials`` builds more of its own, and stand when built nominally as ``stackplan
verify`` builds it (full settling times). Only the plan needs that nominal build: the search
stands on towers whose nominal builds stood (cut short at rest), and one that stood so but
falls with verify's full times is rare, so the towers the search confirms are not built so (but
for a tower of every stone, which ends the search when it stands so).

A tower is named by its objects' ids, bottom first: in the search each is one path.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.build import BuildParams, placement_errors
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


@dataclass
class Confirmations:
    """Every confirmation of one plan's search, and what its builds found.

    ``observed`` objects at the bottom of every tower (a replan's observed tower) get no
    placement error and are never dropped: only the towers above them are counted."""

    trials: int  # confirm_trials
    noise: BuildParams  # the placement errors
    standing: Standing
    rng: np.random.Generator
    observed: int = 0
    tallies: dict[tuple[str, ...], Tally] = field(default_factory=dict)
    nominal: dict[tuple[str, ...], bool] = field(default_factory=dict)  # stood nominally
    held: dict[tuple[str, ...], list[Placement]] = field(default_factory=dict)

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
        """Build the tower from the ground up with placement errors until it has ``builds``
        (default ``trials``) noisy builds, stopping once it has fallen in more than one in ten
        of them; count each build for it and every tower under it. Whether it stands in 9 of
        10 of its builds."""
        key = _key(placements)
        wanted = builds or self.trials
        tally = self.tallies.get(key, Tally())
        if tally.builds < wanted and tally.falls <= wanted // 10:
            for child in self.rng.spawn(wanted - tally.builds):
                errors = placement_errors(len(placements), self.noise, child)
                errors[: self.observed] = [None] * self.observed  # where they were seen
                stood = self.standing(placements, objects, errors)
                for k in range(self.observed + 1, len(key) + 1):
                    below = self.tallies.setdefault(key[:k], Tally())
                    below.builds += 1
                    below.falls += stood < k
                if self.tallies[key].falls > wanted // 10:
                    break
        return self.passes(key)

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


__all__ = ["Confirmations", "Tally", "plan_builds"]
