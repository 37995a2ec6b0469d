"""The contact planner from an observed tower: the plan's own continuation when the
observation is exact, observed objects kept first and never dropped, greedy refuses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stackplan.errors import ParameterError
from stackplan.observation import Observation, observations_of
from stackplan.physics import Pose
from stackplan.physics.build import BuildParams, TowerBuild
from stackplan.planning.api import run_planner
from stackplan.planning.contact import ContactParams, ContactPlanner
from stackplan.verify import verify_plan


def rotation_deg(a: Pose, b: Pose) -> float:
    return float(np.degrees((a.rotation * b.rotation.inv()).magnitude()))


def test_an_exact_observation_gives_the_plans_own_continuation(box_set, quick_contact):
    """Observing the first step at its planned pose and replanning with the same seed, the
    same objects considered and the same parameters gives the same remaining objects, in the
    same order, at the same targets to within a millimetre and a degree.

    What "the same" can mean: the observed tower is rebuilt from its poses in a world of its
    own, not continued from the search's build, so its physics (its contact points above all)
    is close to the original's, not identical."""
    plan = run_planner(box_set, parameters=quick_contact, seed=5, n_objects=4)
    assert plan.count == 4
    observed_steps = 1
    observed = observations_of(plan.placements[:observed_steps])
    new = run_planner(
        box_set,
        parameters=quick_contact,
        seed=5,
        object_ids=plan.extra["objects_considered"],
        observed=observed,
    )
    assert new.object_ids == plan.object_ids
    for k, (a, b) in enumerate(zip(plan.placements, new.placements, strict=True)):
        assert np.linalg.norm(a.pose.position - b.pose.position) < 1e-3, k
        assert rotation_deg(a.pose, b.pose) < 1.0, k
        assert bool(b.extra.get("observed")) == (k < observed_steps)
    assert new.extra["observed"] == [o.object_id for o in observed]
    objects = [box_set.get(i) for i in new.object_ids]
    assert verify_plan(new, objects, BuildParams()).stands


def test_the_rest_is_planned_on_the_tower_where_it_was_observed(box_set, quick_contact):
    """A box observed 3 cm off the origin: the next box goes on it, not where it would have.
    (Turned 10 degrees: Bullet keeps two contact points of a box flat on the ground square to
    the axes, and the planner's support polygon would be a line.)"""
    turned = Rotation.from_euler("z", 10, degrees=True)
    seen = Observation("box0", Pose.from_rotation([0.03, -0.02, 0.025], turned))
    new = run_planner(
        box_set,
        parameters=quick_contact,
        seed=0,
        object_ids=["box0", "box1", "box2"],
        observed=[seen],
    )
    assert new.object_ids[0] == "box0" and new.count == 3
    assert np.array_equal(new.placements[0].pose.position, seen.pose.position)
    above = new.placements[1].pose.position
    assert above[2] == pytest.approx(0.075, abs=0.004)
    assert np.hypot(above[0] - 0.03, above[1] + 0.02) < 0.03  # on the box, where it is


def test_the_confirmation_never_drops_the_observed_objects(box_set, quick_contact):
    class Falls(TowerBuild):
        """A judge under which nothing stands: every check fails, every confirmation drops."""

        def stands(self):
            return False

        def hold(self):
            super().hold()
            return False

    observed = [
        Observation("box0", Pose([0, 0, 0.025], [0, 0, 0, 1])),
        Observation("box1", Pose([0, 0, 0.075], [0, 0, 0, 1])),
    ]
    params = ContactParams(**{**quick_contact, "confirm_trials": 2})
    result = ContactPlanner(params, builder=Falls).plan(
        [box_set.get(i) for i in ("box0", "box1", "box2")],
        rng=np.random.default_rng(0),
        observed=observed,
    )
    assert [p.object_id for p in result.placements] == ["box0", "box1"]
    assert all(p.extra["observed"] for p in result.placements)


def test_a_tower_already_complete_is_all_placed(box_set, quick_contact):
    observed = [Observation("box0", Pose([0, 0, 0.025], [0, 0, 0, 1]))]
    result = ContactPlanner(ContactParams(**quick_contact)).plan(
        [box_set.get("box0")], rng=np.random.default_rng(0), observed=observed
    )
    assert result.count == 1 and result.status.value == "all_placed"


def test_observed_objects_must_be_among_those_considered(box_set, quick_contact):
    seen = [Observation("box4", Pose([0, 0, 0.025], [0, 0, 0, 1]))]
    with pytest.raises(ParameterError, match=r"^observed object\(s\) box4 are not among"):
        run_planner(box_set, parameters=quick_contact, object_ids=["box0", "box1"], observed=seen)


def test_greedy_refuses_an_observed_tower(box_set):
    seen = [Observation("box0", Pose([0, 0, 0.025], [0, 0, 0, 1]))]
    with pytest.raises(ParameterError, match=r"^replan needs the contact planner"):
        run_planner(box_set, planner="greedy", object_ids=["box0", "box1"], observed=seen)
