"""The paper's planner: its three subroutines, the greedy search and run_planner."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.errors import InputFileError, ParameterError
from stackplan.physics import Pose, World
from stackplan.planfile import Status
from stackplan.planning.api import run_planner
from stackplan.planning.paper import (
    GreedyPlanner,
    PaperParams,
    cost_pose,
    evaluate_candidate,
    evaluate_object,
    next_best_pose_search,
    pose_above,
    pose_cost,
    sample_orientation,
    sample_pose,
    valid_pose,
)
from stackplan.planning.registry import make_planner
from stackplan.planning.stack import Candidate, Level, Stack, ground_support
from stackplan.planning.support import SupportPolygon

#: Short settling windows so that whole searches run in a second (the logic is the paper's).
FAST = PaperParams(lambda_steps=120, valid_max_steps=480, cost_steps=120)

BOX_ON_GROUND = Pose([0.0, 0.0, 0.025], [0.0, 0.0, 0.0, 1.0])


def _box_level(obj) -> Level:
    square = SupportPolygon.rectangle([-0.05, -0.05], [0.05, 0.05])
    return Level(obj=obj, pose=BOX_ON_GROUND, support=square)


def _stack(world: World, levels, params: PaperParams = FAST) -> Stack:
    return Stack(
        world,
        levels,
        ground=ground_support(params.ground_half_width_m),
        support_mode=params.stack_support,
    )


# -- sample_pose ---------------------------------------------------------------------------
def test_euler_orientations_are_the_papers_uniform_angles():
    angles = np.random.default_rng(5).uniform(0.0, 2.0 * np.pi, size=3)
    rotation = sample_orientation(np.random.default_rng(5), "euler")
    assert np.allclose(rotation.as_matrix(), Rotation.from_euler("xyz", angles).as_matrix())


def test_so3_orientations_are_uniform_rotations():
    rng = np.random.default_rng(2)
    quats = np.array([sample_orientation(rng, "so3").as_quat() for _ in range(4000)])
    # for uniform rotations E[q_i^2] = 1/4 for each component
    assert np.allclose((quats**2).mean(axis=0), 0.25, atol=0.02)


@pytest.mark.parametrize("orientation", ["euler", "so3"])
def test_sample_pose_meets_its_three_conditions(make_set, orientation):
    objects = make_set(
        {
            "base": trimesh.creation.box([0.2, 0.12, 0.06]),
            "rock": trimesh.convex.convex_hull(
                np.random.default_rng(0).normal(size=(40, 3)) * [0.05, 0.03, 0.02]
            ),
        }
    )
    base, rock = objects.get("base"), objects.get("rock")
    params = dataclasses.replace(FAST, orientation=orientation)
    tilted = Pose.from_euler_xyz([0.01, -0.02, 0.04], [0.05, -0.1, 0.3])
    contacts = SupportPolygon.from_points([[-0.04, -0.03], [0.07, -0.03], [0.05, 0.04]])
    rng = np.random.default_rng(11)
    with World() as world:
        stack = _stack(world, [Level(base, tilted, contacts)], params)
        top = world.aabb(stack.bodies[0])[1, 2]
        with Candidate(world, rock) as candidate:
            for _ in range(25):
                pose = sample_pose(world, stack, candidate.body, rng=rng, params=params)
                # the centre of mass over the centroid of the stack's polygon of support
                assert np.allclose(pose.position[:2], stack.support.centroid_xy, atol=1e-12)
                # the lowest point of the object's bounding box epsilon above the stack's top
                low = world.aabb(candidate.body, pose)[0, 2]
                assert low == pytest.approx(top + params.epsilon_m, abs=1e-9)
                # never in collision with the stack (nor the ground)
                world.set_pose(candidate.body, pose)
                assert world.closest_distance(candidate.body, stack.bodies[0]) > 0
                assert len(world.contacts(candidate.body)) == 0


def test_first_object_goes_over_the_origin_just_above_the_ground(box_set):
    with World() as world:
        stack = _stack(world, [])
        with Candidate(world, box_set.objects[0]) as candidate:
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=FAST)
    assert np.allclose(pose.position, [0.0, 0.0, 0.025 + FAST.epsilon_m])


# -- valid_pose ----------------------------------------------------------------------------
def test_box_dropped_centred_on_a_box_is_valid_with_the_papers_parameters(box_set):
    params = PaperParams()  # lambda = 1500, the paper's values throughout
    lower, upper = box_set.objects[:2]
    with World() as world:
        stack = _stack(world, [_box_level(lower)], params)
        with Candidate(world, upper) as candidate:
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=params)
            validity = valid_pose(world, stack, candidate.body, pose, params=params)
            assert world.is_static(candidate.body)  # the paper disables its gravity on return
    assert validity.valid and validity.reason == "stable"
    assert params.lambda_steps <= validity.steps < params.valid_max_steps
    assert validity.kinetic_energy_j < params.ke_stable_j


def test_sphere_on_a_sphere_is_not_valid(make_set):
    objects = make_set({f"ball{i}": trimesh.creation.icosphere(2, radius=0.05) for i in range(2)})
    lower, upper = objects.objects
    on_ground = Pose([0.0, 0.0, 0.05], [0, 0, 0, 1])
    point = SupportPolygon.from_points([[0.0, 0.0]])
    rng = np.random.default_rng(3)
    with World() as world:
        stack = _stack(world, [Level(lower, on_ground, point)])
        with Candidate(world, upper) as candidate:
            for _ in range(5):
                pose = sample_pose(world, stack, candidate.body, rng=rng, params=FAST)
                validity = valid_pose(world, stack, candidate.body, pose, params=FAST)
                assert not validity.valid
                assert validity.reason in ("left_support", "step_cap")


def test_a_sphere_alone_never_rests_on_three_points(make_set):
    ball = make_set({"ball": trimesh.creation.icosphere(2, radius=0.05)}).objects[0]
    with World() as world:
        stack = _stack(world, [])
        with Candidate(world, ball) as candidate:
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=FAST)
            validity = valid_pose(world, stack, candidate.body, pose, params=FAST)
    assert not validity.valid
    assert validity.reason == "step_cap" and validity.steps == FAST.valid_max_steps


def _wedge_set(make_set):
    """A 10 cm wedge (flat base, slope of 45 degrees falling towards +x) and a 4 cm cube."""
    size = 0.1
    corners = [
        [0, 0, 0],
        [size, 0, 0],
        [0, 0, size],
        [0, size, 0],
        [size, size, 0],
        [0, size, size],
    ]
    return make_set(
        {
            "wedge": trimesh.convex.convex_hull(np.array(corners, dtype=float)),
            "cube": trimesh.creation.box([0.04, 0.04, 0.04]),
        }
    )


def _as_built(obj) -> Pose:
    """The pose that puts an object back where its mesh was before the principal frame."""
    return Pose.from_matrix(np.asarray(obj.metadata["scan_from_object"], dtype=float))


def test_object_that_slides_off_fails_as_soon_as_it_leaves_the_support(make_set):
    objects = _wedge_set(make_set)
    wedge, cube = objects.get("wedge"), objects.get("cube")
    with World() as world:
        stack = _stack(world, [Level(wedge, _as_built(wedge), SupportPolygon(np.zeros((0, 2))))])
        (x_min, _), (x_max, _) = stack.support.bounds_xy
        assert (x_min, x_max) == pytest.approx((0.0, 0.1), abs=1e-4)  # the wedge's footprint
        with Candidate(world, cube) as candidate:
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=FAST)
            validity = valid_pose(world, stack, candidate.body, pose, params=FAST)
            x = world.pose(candidate.body).position[0]
    assert validity.reason == "left_support"
    assert validity.steps < FAST.lambda_steps
    assert x > x_max  # it slid down the slope, off the wedge


def test_stack_is_frozen_during_the_validity_test(box_set):
    lower, upper = box_set.objects[:2]
    with World() as world:
        stack = _stack(world, [_box_level(lower)])
        with Candidate(world, upper) as candidate:
            pose = Pose([0.04, 0.0, 0.0765], [0, 0, 0, 1])
            valid_pose(world, stack, candidate.body, pose, params=FAST)
            assert world.pose(stack.bodies[0]).position == pytest.approx(BOX_ON_GROUND.position)


# -- cost_pose -----------------------------------------------------------------------------
def test_cost_of_a_box_on_a_box_is_beta1_over_its_face(box_set):
    lower, upper = box_set.objects[:2]
    with World() as world:
        stack = _stack(world, [_box_level(lower)])
        with Candidate(world, upper) as candidate:
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=FAST)
            cost = cost_pose(world, stack, candidate, pose, params=FAST)
            assert candidate.active_definition == "convex"  # switched back
            assert world.pose(candidate.body).position == pytest.approx(cost.pose.position)
    # the engine keeps at most four contact points of the 10 cm x 10 cm face, not always the
    # corners: their hull lies within the face and covers most of it
    assert 0.005 < cost.support_area_m2 <= 0.01 * 1.001
    assert cost.cost == pytest.approx(
        FAST.beta1 / cost.support_area_m2 + FAST.beta2 * cost.kinetic_energy_j
    )
    assert cost.pose.position[2] == pytest.approx(0.075, abs=5e-4)
    assert cost.contacts >= 3


def test_cost_is_infinite_without_support_area():
    assert math.isinf(pose_cost(0.0, 0.0, FAST))
    assert pose_cost(0.02, 0.1, FAST) == pytest.approx(100 / 0.02 + 5 * 0.1)


def test_cost_uses_the_full_definition(box_set):
    lower, upper = box_set.objects[:2]
    seen = []
    with World() as world:
        stack = _stack(world, [_box_level(lower)])
        with Candidate(world, upper) as candidate:
            original = world.step

            def spy(n: int = 1) -> None:
                seen.append(candidate.active_definition)
                original(n)

            world.step = spy  # type: ignore[method-assign]
            pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=FAST)
            cost_pose(world, stack, candidate, pose, params=FAST)
    assert seen == ["full"]


# -- state restoration ---------------------------------------------------------------------
def _state(world: World) -> list:
    return [
        (
            b.uid,
            tuple(world.pose(b).position),
            tuple(world.pose(b).quaternion_xyzw),
            tuple(np.concatenate(world.velocity(b))),
            world.is_static(b),
        )
        for b in world.bodies
    ]


@pytest.mark.parametrize("candidates", [1, 7, 20])
def test_world_is_unchanged_after_any_number_of_candidates(box_set, candidates):
    lower, upper = box_set.objects[:2]
    rng = np.random.default_rng(candidates)
    with World() as world:
        stack = _stack(world, [_box_level(lower)])
        with Candidate(world, upper) as candidate:
            before = _state(world)
            outcomes = set()
            for i in range(candidates):
                pose = sample_pose(world, stack, candidate.body, rng=rng, params=FAST)
                if i % 3 == 2:
                    pose = pose.translated([0.045, 0.0, 0.0])  # over the edge: falls off
                validity, _ = evaluate_candidate(world, stack, candidate, pose, params=FAST)
                outcomes.add(validity.valid)
                assert _state(world) == before
                assert candidate.active_definition == "convex"
    if candidates > 3:
        assert outcomes == {True, False}  # both kinds of candidate were undone


def test_an_objects_candidates_do_not_depend_on_what_was_evaluated_before(box_set):
    lower, first, second = box_set.objects[:3]
    rng = np.random.default_rng(4)
    rotations = [sample_orientation(rng) for _ in range(6)]
    levels = [_box_level(lower)]

    def key(trials):
        return [
            (t.validity, None if t.cost is None else (t.cost.cost, tuple(t.cost.pose.position)))
            for t in trials
        ]

    alone = key(evaluate_object(levels, first, rotations, params=FAST))
    with World() as world:
        evaluate_object(levels, second, rotations[::-1], params=FAST, world=world)
        after_other = key(evaluate_object(levels, first, rotations, params=FAST, world=world))
    assert after_other == alone


# -- next_best_pose_search -----------------------------------------------------------------
def test_five_equal_boxes_stack_to_five(box_set):
    result = next_best_pose_search(box_set.objects, rng=np.random.default_rng(0), params=FAST)
    assert result.count == 5
    assert result.status is Status.ALL_PLACED
    assert sorted(p.object_id for p in result.placements) == sorted(box_set.ids)
    heights = [p.pose.position[2] for p in result.placements]
    assert np.allclose(heights, 0.025 + 0.05 * np.arange(5), atol=2e-3)  # each on the last
    assert len(result.trace) == 5
    assert [r.candidates for r in result.trace] == [50, 40, 30, 20, 10]
    for record, placement in zip(result.trace, result.placements, strict=True):
        assert record.chosen == placement.object_id
        assert record.best_cost == placement.cost
        assert sum(record.extra["outcomes"].values()) == record.candidates


def test_search_stops_when_nothing_is_valid(box_set):
    # a ground region of 0.2 mm: every tumbling box leaves it, so no first object is valid
    params = dataclasses.replace(FAST, n_samples=2, ground_half_width_m=1e-4)
    result = next_best_pose_search(box_set.objects, rng=np.random.default_rng(0), params=params)
    assert result.count == 0
    assert result.status is Status.NO_VALID_CANDIDATE
    assert result.trace[0].valid == 0 and result.trace[0].chosen is None
    assert result.trace[0].extra["outcomes"] == {"left_support": 10}


def test_max_layers_stops_the_search(box_set):
    params = dataclasses.replace(FAST, n_samples=2, max_layers=2)
    result = next_best_pose_search(box_set.objects, rng=np.random.default_rng(0), params=params)
    assert result.count == 2
    assert result.status is Status.LIMIT_REACHED


def test_progress_reports_every_candidate(box_set):
    events = []
    params = dataclasses.replace(FAST, n_samples=2, max_layers=2)
    next_best_pose_search(
        box_set.objects[:3], rng=np.random.default_rng(0), params=params, progress=events.append
    )
    assert [(e.layer, e.candidates_tried, e.candidates_total, e.placed) for e in events] == [
        *((0, i, 6, 0) for i in range(1, 7)),
        *((1, i, 4, 1) for i in range(1, 5)),
    ]
    assert events[-1].best_cost is not None


# -- parameters and the planner interface --------------------------------------------------
def test_defaults_are_the_papers():
    params = PaperParams()
    assert (params.n_samples, params.epsilon_m, params.lambda_steps) == (10, 0.001, 1500)
    assert (params.min_contacts, params.beta1, params.beta2) == (3, 100.0, 5.0)
    assert params.orientation == "euler"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_samples": 0}, r"n_samples must be an integer >= 1, got 0"),
        ({"lambda_steps": 2.5}, r"lambda_steps must be an integer >= 1, got 2.5"),
        ({"epsilon_m": -0.001}, r"epsilon_m must be a positive number, got -0.001"),
        ({"valid_max_steps": 100}, r"valid_max_steps \(100\) must be >= lambda_steps \(1500\)"),
        ({"orientation": "quaternion"}, r"orientation must be 'euler' or 'so3'"),
        ({"stack_support": "base"}, r"stack_support must be 'footprint' or 'contacts'"),
        ({"max_layers": 0}, r"max_layers must be None or an integer >= 1"),
    ],
)
def test_bad_parameters_are_named(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        PaperParams(**kwargs)


def test_registry_builds_the_greedy_planner():
    planner = make_planner("greedy", {"n_samples": 3})
    assert isinstance(planner, GreedyPlanner)
    assert planner.parameters() == dataclasses.asdict(PaperParams(n_samples=3))
    with pytest.raises(ParameterError, match=r"planner 'greedy': .*'bogus'"):
        make_planner("greedy", {"bogus": 1})
    with pytest.raises(ParameterError, match=r"unknown planner 'nope' \(known: .*greedy"):
        make_planner("nope")


# -- run_planner ---------------------------------------------------------------------------
FAST_DICT = {"lambda_steps": 120, "valid_max_steps": 480, "cost_steps": 120, "n_samples": 3}


def test_same_seed_gives_the_same_plan_and_another_seed_another(box_set):
    first = run_planner(box_set, planner="greedy", parameters=FAST_DICT, seed=7, n_objects=3)
    again = run_planner(box_set, planner="greedy", parameters=FAST_DICT, seed=7, n_objects=3)
    other = run_planner(box_set, planner="greedy", parameters=FAST_DICT, seed=8, n_objects=3)
    assert first.count >= 2
    for a, b in zip(first.placements, again.placements, strict=True):
        assert a.object_id == b.object_id
        assert np.array_equal(a.pose.position, b.pose.position)
        assert np.array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)
        assert a.cost == b.cost
    assert first.to_dict()["steps"] == again.to_dict()["steps"]
    assert first.to_dict()["steps"] != other.to_dict()["steps"]


def test_run_planner_fills_every_field(box_set):
    plan = run_planner(box_set, planner="greedy", parameters=FAST_DICT, seed=3, n_objects=4)
    subset_rng, _ = np.random.default_rng(3).spawn(2)
    drawn = [box_set.objects[int(i)].id for i in subset_rng.choice(5, size=4, replace=False)]
    assert plan.extra["objects_considered"] == drawn  # in the order drawn
    assert list(plan.object_hashes) == drawn
    assert plan.object_hashes == {i: box_set.get(i).sha256 for i in drawn}
    assert plan.manifest_sha256 == box_set.manifest_sha256
    assert plan.objects_root == str(box_set.root.resolve())
    assert plan.planner == "greedy" and plan.seed == 3
    assert plan.parameters == dataclasses.asdict(PaperParams(**FAST_DICT))
    assert plan.simulation["time_step_s"] == pytest.approx(1 / 240)
    assert plan.status in (Status.ALL_PLACED, Status.NO_VALID_CANDIDATE)
    assert plan.planning_seconds > 0
    assert len(plan.trace) >= plan.count
    corners = np.array(np.meshgrid(*box_set.objects[0].bounds_m.T)).reshape(3, -1).T  # (8, 3)
    top = max(p.pose.transform_points(corners)[:, 2].max() for p in plan.placements)
    assert plan.height_m == pytest.approx(top, abs=1e-6)


def test_run_planner_with_given_ids_uses_exactly_those(box_set):
    plan = run_planner(box_set, planner="greedy", parameters=FAST_DICT, object_ids=["box3", "box1"])
    assert plan.extra["objects_considered"] == ["box3", "box1"]
    assert set(plan.object_ids) <= {"box3", "box1"}


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"n_objects": 9}, ParameterError, r"n_objects must be between 1 and 5 .* got 9"),
        ({"n_objects": 0}, ParameterError, r"n_objects must be between 1 and 5"),
        ({"n_objects": 2, "object_ids": ["box0"]}, ParameterError, r"either object_ids or"),
        ({"object_ids": ["box0", "box0"]}, ParameterError, r"object_ids repeats box0"),
        ({"object_ids": ["rock"]}, InputFileError, r"objects.json: no object with id 'rock'"),
        ({"seed": -1}, ParameterError, r"seed must be a non-negative integer, got -1"),
    ],
)
def test_run_planner_rejects_bad_selections(box_set, kwargs, error, message):
    with pytest.raises(error, match=message):
        run_planner(box_set, planner="greedy", parameters=FAST_DICT, **kwargs)
