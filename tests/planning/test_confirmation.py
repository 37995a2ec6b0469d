"""The contact planner's confirmations: noisy builds counted for every tower under the one
built, shared by the towers that share their lower stones."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from stackplan.physics.build import BuildParams
from stackplan.physics.pose import Pose
from stackplan.planfile import Placement
from stackplan.planning.confirmation import Confirmations, Tally


class Recorded:
    """A noisy build that records what is placed on it, and where; ``falls`` fall."""

    falls: ClassVar[frozenset[str]] = frozenset()
    made: ClassVar[list[Recorded]] = []

    def __init__(self) -> None:
        self.placed: list[tuple[str, tuple | None]] = []  # every placement: id, error
        self.ids: list[str] = []  # the tower now
        Recorded.made.append(self)

    def place(self, placement, obj, error=None) -> bool:
        self.placed.append((obj.id, None if error is None else tuple(error[0])))
        self.ids.append(obj.id)
        return obj.id not in self.falls

    def mark(self) -> int:
        return len(self.ids)

    def rewind(self, mark: int) -> None:
        del self.ids[mark:]

    def forget(self, mark: int) -> None:
        pass

    def stands(self) -> bool:
        return True

    def close(self) -> None:
        pass


def test_a_tower_holds_only_while_every_tower_under_it_stands_in_its_noisy_builds(box_set):
    """A lower tower that passed its own confirmation by luck is found out by the noisy
    builds of the towers on it: they are builds of it too."""
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    steps = [Placement(b.id, Pose.identity(), 0.0, 0.0, 0.0) for b in boxes]

    def never_built(placements, objects, errors):
        raise AssertionError("enough builds already: nothing is built")

    found = Confirmations(10, BuildParams(), never_built, Recorded, np.random.default_rng(0))
    found.shared[("box0", "box1", "box2")] = dict.fromkeys(range(10), True)
    found.tallies = {
        ("box0",): Tally(30, 0),
        ("box0", "box1"): Tally(30, 3),
        ("box0", "box1", "box2"): Tally(10, 0),
    }
    assert found.holds(steps, boxes)  # box1 on box0 fell in 3 of 30: 1 in 10
    found.tallies[("box0", "box1")] = Tally(30, 4)
    assert not found.holds(steps, boxes)
    found.tallies[("box0", "box1", "box2")] = Tally(10, 2)
    found.tallies[("box0", "box1")] = Tally(30, 0)
    assert not found.holds(steps, boxes)  # 2 falls of 10 is more than 1 in 10


def test_the_plan_is_the_tallest_tower_that_also_stands_built_as_verify_builds_it(box_set):
    """Only the plan is built nominally with verify's full times: a tower that held in its
    noisy builds but falls so is not the plan, the one under it is."""
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    steps = [Placement(b.id, Pose.identity(), 0.0, 0.0, 0.0) for b in boxes]
    nominal_builds = []

    def standing(placements, objects, errors):
        if errors is not None:
            return len(placements)  # every noisy build stands
        nominal_builds.append(len(placements))
        return 2  # nominally the third box falls

    found = Confirmations(10, BuildParams(), standing, Recorded, np.random.default_rng(0))
    assert found.holds(steps, boxes)  # the noisy builds alone: no nominal build yet
    assert nominal_builds == []
    plan = found.best({b.id: b for b in boxes})
    assert [p.object_id for p in plan] == ["box0", "box1"]
    assert nominal_builds == [3, 2]


def test_towers_that_share_their_lower_stones_share_their_builds(box_set):
    """Build i of a tower on the same lower stones places only its own stones, on the lower
    stones as they stood in build i of the tower confirmed before, with the same errors."""
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2", "box3")]
    steps = [Placement(b.id, Pose.identity(), 0.0, 0.0, 0.0) for b in boxes]

    def fresh(placements, objects, errors):
        raise AssertionError("the shared builds are enough: nothing is built from the ground")

    Recorded.made = []
    noise = BuildParams(noise_mm=2.0, noise_deg=2.0)
    found = Confirmations(10, noise, fresh, Recorded, np.random.default_rng(0))
    assert found.holds(steps[:3], boxes[:3])
    assert found.holds([*steps[:2], steps[3]], [*boxes[:2], boxes[3]])
    assert len(Recorded.made) == 10
    for build in Recorded.made:
        assert [i for i, _ in build.placed] == ["box0", "box1", "box2", "box3"]
    errors = [dict(build.placed) for build in Recorded.made]
    assert len({e["box1"] for e in errors}) == 10  # each build its own errors
    assert found.tallies[("box0", "box1")] == Tally(10, 0)  # counted once per shared build


def test_a_tower_on_one_that_fell_in_a_shared_build_fell_in_it_unbuilt(box_set):
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    steps = [Placement(b.id, Pose.identity(), 0.0, 0.0, 0.0) for b in boxes]
    Recorded.made, Recorded.falls = [], frozenset({"box1"})
    try:
        found = Confirmations(10, BuildParams(), None, Recorded, np.random.default_rng(0))
        assert not found.confirm(steps[:2], boxes[:2])  # falls in its first two builds
        assert not found.confirm(steps, boxes)
        assert [len(build.placed) for build in Recorded.made] == [2, 2]
        assert found.tallies[("box0", "box1", "box2")] == Tally(2, 2)
    finally:
        Recorded.falls = frozenset()
