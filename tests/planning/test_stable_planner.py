"""The stability planner end to end on fixtures whose right answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.planning.api import run_planner
from stackplan.planning.beam import StableParams, stable_search
from stackplan.planning.planfile import resolve_plan_objects
from stackplan.planning.registry import make_planner, planner_names
from stackplan.verify import verify_plan

#: Small searches keep the tests fast; the defaults are for rocks.
QUICK = {"simulated": 6, "yaws": 1, "poses_per_object": 2}


def _wedge(size: float = 0.1) -> trimesh.Trimesh:
    """A right triangular prism: flat base, vertical back, 45-degree slope."""
    points = np.array(
        [[0, 0, 0], [size, 0, 0], [0, 0, size], [0, size, 0], [size, size, 0], [0, size, size]],
        dtype=float,
    )
    return trimesh.convex.convex_hull(points)


@pytest.fixture
def shrinking_boxes(make_set):
    """Four boxes of decreasing size, listed out of order."""
    sizes = {"b2": 0.12, "b0": 0.2, "b3": 0.08, "b1": 0.16}
    return make_set({k: trimesh.creation.box([v, 0.9 * v, 0.04]) for k, v in sizes.items()})


def test_registered_and_parameters_checked():
    assert "stable" in planner_names()
    planner = make_planner("stable", {"beam_width": 2, "weights": {"top": 0.0}})
    assert planner.params.search.beam_width == 2
    assert planner.params.weights.top == 0.0
    assert planner.parameters()["search"]["beam_width"] == 2
    with pytest.raises(ParameterError, match="unknown parameter 'bogus'"):
        make_planner("stable", {"bogus": 1})
    with pytest.raises(ParameterError, match="unknown weights parameter 'nope'"):
        make_planner("stable", {"weights": {"nope": 1}})
    with pytest.raises(ParameterError, match=r"search\.beam_width must be an integer >= 1, got 0"):
        StableParams.from_values(beam_width=0)


def test_boxes_of_decreasing_size_stack_largest_first(shrinking_boxes):
    plan = run_planner(shrinking_boxes, planner="stable", parameters=QUICK, seed=0)
    assert plan.object_ids == ("b0", "b1", "b2", "b3")
    assert plan.status.value == "all_placed"
    report = verify_plan(plan, resolve_plan_objects(plan, shrinking_boxes))
    assert report.stands
    # each box sits on the one below, centred to within a centimetre
    xy = np.array([p.pose.position[:2] for p in plan.placements])
    assert np.abs(xy - xy[0]).max() < 0.01


def test_wedge_rests_on_a_face_and_carries_nothing_on_its_slope(make_set):
    objects = make_set(
        {
            "base": trimesh.creation.box([0.2, 0.2, 0.04]),
            "wedge": _wedge(0.1),
            "cap": trimesh.creation.box([0.06, 0.06, 0.03]),
        }
    )
    plan = run_planner(objects, planner="stable", parameters=QUICK, seed=1)
    assert set(plan.object_ids) == {"base", "wedge", "cap"}
    report = verify_plan(plan, resolve_plan_objects(plan, objects))
    assert report.stands
    wedge = objects.get("wedge")
    placement = plan.placements[plan.object_ids.index("wedge")]
    hull = wedge.load_mesh().convex_hull
    normals = placement.pose.rotation.apply(np.array(hull.face_normals))
    # the wedge lies on one of its faces: some face normal points straight down
    assert normals[:, 2].min() < -np.cos(np.radians(2.0))
    if plan.object_ids.index("wedge") < len(plan.object_ids) - 1:
        # whatever stands on the wedge stands on a level face of it, never on the slope
        assert normals[:, 2].max() > np.cos(np.radians(2.0))
    # a wedge cannot carry anything on its 45-degree slope: every face it carries is level
    assert placement.extra["terms"]["tilt_rad"] < np.radians(3.0)


def test_same_seed_same_plan(shrinking_boxes):
    objects = list(shrinking_boxes)[:3]
    params = StableParams.from_values(**QUICK, noise={"trials": 1})
    first = stable_search(objects, rng=np.random.default_rng(5), params=params)
    second = stable_search(objects, rng=np.random.default_rng(5), params=params)
    assert [p.object_id for p in first.placements] == [p.object_id for p in second.placements]
    for a, b in zip(first.placements, second.placements, strict=True):
        np.testing.assert_array_equal(a.pose.position, b.pose.position)
        np.testing.assert_array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)
        assert a.cost == b.cost


def test_beam_lookahead_refinement_and_noise_paths(shrinking_boxes):
    params = StableParams.from_values(
        **QUICK,
        beam_width=2,
        branch=2,
        lookahead=1,
        lookahead_simulated=2,
        refine={"refined": 1, "iterations": 1, "population": 2, "elites": 1},
        noise={"trials": 1},
    )
    three = [shrinking_boxes.get(i) for i in ("b2", "b0", "b1")]
    result = stable_search(three, rng=np.random.default_rng(0), params=params)
    assert [p.object_id for p in result.placements] == ["b0", "b1", "b2"]
    layers = result.trace
    assert sum(r.extra["refine_evaluations"] for r in layers) > 0
    assert sum(r.extra["noise_judged"] for r in layers) > 0
    assert all(p.extra["noise_standing"] == 1.0 for p in result.placements)
