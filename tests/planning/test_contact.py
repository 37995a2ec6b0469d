"""The contact planner: geometric candidates on the tower's top, statics, physics, a
depth-first search over the order."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from threadpoolctl import threadpool_info

from stackplan.errors import ParameterError
from stackplan.geometry import heightmap
from stackplan.physics.build import BuildParams, TowerBuild
from stackplan.planning.api import run_planner
from stackplan.planning.contact import SEARCH_SETTLE_S, ContactParams, ContactPlanner
from stackplan.planning.placement import (
    PROUD_M,
    candidates,
    rocking_rise,
    shape_of,
    tower_of,
)
from stackplan.verify import verify_plan


def test_a_box_on_a_box_is_offered_face_to_face_at_the_right_height(make_set):
    objects = make_set(
        {"low": trimesh.creation.box([0.2, 0.2, 0.1]), "up": trimesh.creation.box([0.1, 0.1, 0.06])}
    )
    low, up = objects.get("low"), objects.get("up")
    rng = np.random.default_rng(0)
    shapes = {o.id: shape_of(o, resting=1, yaws=1, rng=rng) for o in (low, up)}
    base, _ = candidates([shapes["low"]], tower_of([], shapes, [], []), per_orientation=1)
    lying = base[0].pose
    assert lying.position[2] == pytest.approx(0.05 + PROUD_M, abs=1e-3)  # flat on the ground
    ground = (
        np.array([[0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [0.0, -0.1, 0.0]]),
        np.tile([0, 0, 1.0], (3, 1)),
        0.64,
    )
    tower = tower_of([low], shapes, [lying], [ground])
    found, touches = candidates([shapes["up"]], tower, per_orientation=2)
    assert touches > 10 and found
    best = found[0]
    top = lying.transform_points(shapes["low"].points)[:, 2].max()
    assert best.pose.position[2] == pytest.approx(top + 0.03 + 2 * PROUD_M, abs=1.5e-3)
    assert best.extra["tilt_deg"] < 1.0  # face to face, not on an edge
    assert best.margin_m > 0.03  # its centre of mass well inside the lower box's top


def test_it_stacks_boxes_into_a_tower_that_stands_in_verify(box_set, quick_contact):
    plan = run_planner(box_set, planner="contact", parameters=quick_contact, seed=0, n_objects=4)
    assert plan.count == 4
    heights = [p.pose.position[2] for p in plan.placements]
    assert np.all(np.diff(heights) == pytest.approx(0.05, abs=0.004))  # one on the other
    report = verify_plan(plan, [box_set.get(p.object_id) for p in plan.placements], BuildParams())
    assert report.stands


def test_the_same_seed_gives_the_same_plan(rock_set):
    parameters = {
        "resting": 2,
        "yaws": 2,
        "finalists": 2,
        "confirm_trials": 2,
    }
    first = run_planner(rock_set, planner="contact", parameters=parameters, seed=4, n_objects=3)
    second = run_planner(rock_set, planner="contact", parameters=parameters, seed=4, n_objects=3)
    assert [p.object_id for p in first.placements] == [p.object_id for p in second.placements]
    for a, b in zip(first.placements, second.placements, strict=True):
        assert np.array_equal(a.pose.position, b.pose.position)
        assert np.array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)
    assert first.parameters == second.parameters and first.seed == second.seed == 4


def test_a_dead_end_sends_the_search_back_to_try_another_stone(box_set, quick_contact):
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    params = ContactParams(**quick_contact)
    plain = ContactPlanner(params).plan(boxes, rng=np.random.default_rng(0))
    assert plain.count == 3
    second = plain.placements[1].object_id

    class NothingOnSecond(TowerBuild):
        """A judge under which whatever is placed right on ``second`` falls."""

        def place(self, placement, obj, error=None):
            below = self.bodies[-1].obj.id if self.bodies else None
            return super().place(placement, obj, error) and below != second

    judged = ContactPlanner(params, builder=NothingOnSecond).plan(
        boxes, rng=np.random.default_rng(0)
    )
    # the first tower ends on ``second``; the search goes back a layer and puts it on top
    assert [p.object_id for p in judged.placements][-1] == second
    assert judged.count == 3
    assert judged.extra["search"]["dead_ends"] >= 2


def test_a_full_tower_that_fails_its_confirmation_sends_the_search_back(box_set, quick_contact):
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    params = ContactParams(**quick_contact)
    plain = [
        p.object_id
        for p in ContactPlanner(params).plan(boxes, rng=np.random.default_rng(0)).placements
    ]
    assert len(plain) == 3

    class PlainOrderFalls(TowerBuild):
        """A judge under which the plain plan's tower, whole, falls in its confirmation."""

        def hold(self):
            return super().hold() and [b.obj.id for b in self.bodies] != plain

    judged = ContactPlanner(params, builder=PlainOrderFalls).plan(
        boxes, rng=np.random.default_rng(0)
    )
    # the climb placed every box, but that tower fell: the search goes back and finds another
    assert judged.count == 3
    assert [p.object_id for p in judged.placements] != plain


def test_the_plan_is_confirmed_again_once_chosen(box_set):
    """A tower that passed its confirmation by luck is not the plan: chosen, it is built
    again with fresh placement errors, and the tower under it, which stood in all of its
    builds, is the plan instead."""
    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    params = ContactParams(resting=1, yaws=2, finalists=2, confirm_trials=10)
    plain = ContactPlanner(params).plan(boxes, rng=np.random.default_rng(0))
    assert plain.count == 3

    class LuckyTop(TowerBuild):
        """A judge under which the third box falls in every noisy build after the tenth."""

        builds = 0

        def place(self, placement, obj, error=None):
            stood = super().place(placement, obj, error)
            if self.nominal or len(self.bodies) < 3:
                return stood
            LuckyTop.builds += 1
            return stood and LuckyTop.builds <= 10

    judged = ContactPlanner(params, builder=LuckyTop).plan(boxes, rng=np.random.default_rng(0))
    assert LuckyTop.builds > 10
    assert [p.object_id for p in judged.placements] == [p.object_id for p in plain.placements][:2]


def test_a_plan_runs_its_linear_algebra_on_one_thread(box_set, quick_contact):
    """numpy's BLAS threads bring a plan no speed and crowd the cores of a sweep: a planner
    runs with one, and the caller's setting is back afterwards."""
    before = [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]
    seen = []

    def progress(event):
        seen.extend(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")

    run_planner(box_set, planner="contact", parameters=quick_contact, seed=0, progress=progress)
    assert seen and set(seen) == {1}
    after = [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]
    assert after == before


def test_the_expansions_budget_ends_the_search(box_set, quick_contact):
    plan = run_planner(
        box_set,
        planner="contact",
        parameters={**quick_contact, "expansions": 2},
        seed=0,
        n_objects=4,
    )
    assert plan.count == 2
    assert plan.status.value == "limit_reached"
    assert plan.extra["search"]["expansions"] == 2


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"yaws": 0}, r"^yaws must be an integer >= 1, got 0"),
        ({"expansions": 1.5}, r"^expansions must be an integer >= 1, got 1.5"),
        ({"noise_deg": -1.0}, r"^noise_deg must be"),
        ({"noise_mm": "a"}, r"^noise_mm must be"),
        ({"resting": 0}, r"^resting must be an integer >= 1, got 0"),
    ],
)
def test_bad_parameters_get_one_line_naming_the_parameter(values, message):
    with pytest.raises(ParameterError, match=message):
        ContactParams(**values)


def test_the_search_builds_its_checks_with_the_judge_it_is_given(box_set, quick_contact):
    refused = "box1"

    class Refuses(TowerBuild):
        """A judge under which ``refused`` falls wherever it goes."""

        def place(self, placement, obj, error=None):
            return super().place(placement, obj, error) and obj.id != refused

    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    params = ContactParams(**quick_contact)
    judged = ContactPlanner(params, builder=Refuses).plan(boxes, rng=np.random.default_rng(0))
    plain = ContactPlanner(params).plan(boxes, rng=np.random.default_rng(0))
    assert refused in [p.object_id for p in plain.placements]
    assert [p.object_id for p in judged.placements] == [
        p.object_id for p in plain.placements if p.object_id != refused
    ]


def test_only_the_search_cuts_a_stones_settling_short(box_set, quick_contact):
    """The search's builds (its nominal checks and its shared noisy builds) give a stone
    ``SEARCH_SETTLE_S`` to come to rest; the plan's own builds, nominal and noisy, verify's
    settling time."""
    made = []

    class Recorded(TowerBuild):
        def __init__(self, params, simulation, *, nominal=True, rest_speed_mm_s=0.0):
            super().__init__(params, simulation, nominal=nominal, rest_speed_mm_s=rest_speed_mm_s)
            made.append((nominal, rest_speed_mm_s > 0, params.settle_s, params.noise_mm > 0))

    boxes = [box_set.get(i) for i in ("box0", "box1", "box2")]
    params = ContactParams(**{**quick_contact, "confirm_trials": 2})
    plan = ContactPlanner(params, builder=Recorded).plan(boxes, rng=np.random.default_rng(0))
    assert plan.count == 3
    verify_s = BuildParams().settle_s
    assert SEARCH_SETTLE_S < verify_s
    assert set(made) == {
        (True, True, SEARCH_SETTLE_S, False),  # the search's nominal checks
        (False, True, SEARCH_SETTLE_S, True),  # its shared noisy builds
        (False, True, verify_s, True),  # the plan's own noisy builds from the ground up
        (True, False, verify_s, False),  # the plan's nominal build, as verify's
    }


def _resting(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Surface points of ``mesh`` resting on the ground and its centre of mass (over the
    origin)."""
    points = heightmap.surface_points(mesh, spacing_m=0.0015) - mesh.center_mass
    com = np.array([0.0, 0.0, -points[:, 2].min()])
    return points + com, com


@pytest.mark.parametrize(
    ("mesh", "low", "high"),
    [
        # a box on its face lifts its centre of mass over an edge: a sin t - h (1 - cos t)
        (trimesh.creation.box([0.2, 0.2, 0.1]), 0.0145, 0.0155),
        # a ball rolls with no barrier
        (trimesh.creation.icosphere(subdivisions=4, radius=0.05), -0.0003, 0.0003),
        # a slender post barely has one: 0.01 sin t - 0.1 (1 - cos t)
        (trimesh.creation.box([0.02, 0.02, 0.2]), 0.0001, 0.0006),
    ],
    ids=["box", "ball", "post"],
)
def test_the_rocking_test_measures_the_barrier_to_roll_over(mesh, low, high):
    points, com = _resting(mesh)
    assert low <= rocking_rise(points, com, com, None) <= high
