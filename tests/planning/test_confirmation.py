"""The contact planner's confirmations: noisy builds counted for every tower under the one
built."""

from __future__ import annotations

import numpy as np

from stackplan.physics.build import BuildParams
from stackplan.physics.pose import Pose
from stackplan.planfile import Placement
from stackplan.planning.confirmation import Confirmations, Tally


def test_a_tower_holds_only_while_every_tower_under_it_stands_in_its_noisy_builds(box_set):
    """A lower tower that passed its own confirmation by luck is found out by the noisy
    builds of the towers on it: they are builds of it too."""
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    steps = [Placement(b.id, Pose.identity(), 0.0, 0.0, 0.0) for b in boxes]

    def never_built(placements, objects, errors):
        raise AssertionError("enough builds already: nothing is built")

    found = Confirmations(10, BuildParams(), never_built, np.random.default_rng(0))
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

    found = Confirmations(10, BuildParams(), standing, np.random.default_rng(0))
    assert found.holds(steps, boxes)  # the noisy builds alone: no nominal build yet
    assert nominal_builds == []
    plan = found.best({b.id: b for b in boxes})
    assert [p.object_id for p in plan] == ["box0", "box1"]
    assert nominal_builds == [3, 2]
