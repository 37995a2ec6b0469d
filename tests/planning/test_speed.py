"""Speed-ups of the paper's planner that must not change it, and the early stop that may.

- The state saved once per object gives the trials of a snapshot per candidate (the plain
  reference), bit for bit.
- Parallel evaluation in worker processes gives the serial run's trials and plan, bit for bit.
- The early stop (an option, off by default) agrees with the full run where the answer is
  clear, and reaches it in fewer steps.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.cli.main import main
from stackplan.errors import ParameterError
from stackplan.physics import Pose, SimParams, World
from stackplan.planfile import load_plan
from stackplan.planning.api import run_planner
from stackplan.planning.paper import (
    PaperParams,
    Trial,
    cost_pose,
    evaluate_candidate,
    evaluate_object,
    next_best_pose_search,
    pose_above,
    sample_orientation,
    valid_pose,
)
from stackplan.planning.parallel import (
    ObjectTask,
    ProcessEvaluator,
    SerialEvaluator,
    make_evaluator,
    resolve_workers,
)
from stackplan.planning.stack import Candidate, Level, Stack, ground_support
from stackplan.planning.support import SupportPolygon

#: Short settling windows so that whole searches run in a second (the logic is the paper's).
FAST = PaperParams(lambda_steps=120, valid_max_steps=480, cost_steps=120)

BOX_ON_GROUND = Pose([0.0, 0.0, 0.025], [0.0, 0.0, 0.0, 1.0])


#: The early stop's agreement with the full runs was measured at the old default friction
#: (0.4 per body, 0.16 per contact); at 0.8 it is not the same test.
EARLY_FRICTION = 0.4
EARLY_SIM = SimParams(ground_friction=EARLY_FRICTION)


def _gripping(objects, friction: float = EARLY_FRICTION):
    return tuple(dataclasses.replace(o, friction=friction) for o in objects)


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


def _key(trials: list[Trial]) -> list[tuple]:
    """Everything a trial says, exactly (floats compared bit for bit)."""
    out = []
    for t in trials:
        cost = t.cost
        out.append(
            (
                t.sample,
                tuple(t.pose.position),
                tuple(t.pose.quaternion_xyzw),
                t.validity,
                None
                if cost is None
                else (
                    cost.cost,
                    cost.kinetic_energy_j,
                    tuple(cost.pose.position),
                    tuple(cost.pose.quaternion_xyzw),
                    tuple(cost.support.vertices_xy.ravel()),
                    cost.contacts,
                    cost.tower_shift_m,
                    cost.steps,
                ),
            )
        )
    return out


def _reference_trials(levels, obj, rotations, params: PaperParams) -> list[Trial]:
    """The plain loop: an emptied world, then a World.snapshot (a saveState) per candidate."""
    with World() as world:
        stack = _stack(world, levels, params)
        trials = []
        with Candidate(world, obj) as candidate:
            for sample, rotation in enumerate(rotations):
                pose = pose_above(world, stack, candidate.body, rotation, params=params)
                validity, cost = evaluate_candidate(world, stack, candidate, pose, params=params)
                trials.append(Trial(sample, pose, validity, cost))
    return trials


def _mixed_set(make_set):
    """Boxes, a slab and two small rocks: candidates that rest, tumble, slide and fall."""
    rng = np.random.default_rng(11)
    return make_set(
        {
            "box": trimesh.creation.box([0.1, 0.1, 0.05]),
            "slab": trimesh.creation.box([0.14, 0.08, 0.03]),
            "rock_a": trimesh.convex.convex_hull(rng.normal(size=(40, 3)) * [0.04, 0.03, 0.02]),
            "rock_b": trimesh.convex.convex_hull(rng.normal(size=(40, 3)) * [0.03, 0.03, 0.025]),
            "cube": trimesh.creation.box([0.05, 0.05, 0.05]),
        }
    )


# -- exact: the state saved once per object ------------------------------------------------
@pytest.mark.parametrize("on_box", [False, True])
def test_saving_the_state_once_per_object_gives_the_reference_trials(make_set, on_box):
    objects = _mixed_set(make_set)
    levels = [_box_level(objects.get("box"))] if on_box else []
    rng = np.random.default_rng(2)
    for obj in objects.objects[1:]:
        rotations = [sample_orientation(rng) for _ in range(6)]
        fast = evaluate_object(levels, obj, rotations, params=FAST)
        assert _key(fast) == _key(_reference_trials(levels, obj, rotations, FAST))


def test_checkpoint_restores_poses_velocities_and_frozen_flags_every_time(box_set):
    lower, upper = box_set.objects[:2]
    with World() as world:
        stack = _stack(world, [_box_level(lower)])
        with Candidate(world, upper) as candidate:

            def state():
                return [
                    (
                        tuple(world.pose(b).position),
                        tuple(world.pose(b).quaternion_xyzw),
                        tuple(np.concatenate(world.velocity(b))),
                        world.is_static(b),
                    )
                    for b in world.bodies
                ]

            before = state()
            with world.checkpoint() as restore:
                for shift in (0.0, 0.045, 0.01):
                    pose = pose_above(
                        world, stack, candidate.body, Rotation.identity(), params=FAST
                    )
                    pose = pose.translated([shift, 0.0, 0.0])
                    if valid_pose(world, stack, candidate.body, pose, params=FAST):
                        cost_pose(world, stack, candidate, pose, params=FAST)
                    assert state() != before
                    restore()
                    assert state() == before
            assert state() == before


# -- exact: parallel evaluation ------------------------------------------------------------
def test_parallel_evaluation_gives_the_serial_trials_and_plan(make_set):
    objects = _mixed_set(make_set)
    rng = np.random.default_rng(5)
    box = objects.get("box")
    tasks = [
        ObjectTask(levels, obj, tuple(sample_orientation(rng) for _ in range(3)))
        for levels in ((), (_box_level(box),))
        for obj in objects.objects[1:]
    ]
    with SerialEvaluator(FAST, evaluate_object) as serial:
        expected = serial.evaluate(tasks)
    seen = []
    params = dataclasses.replace(FAST, n_samples=3, workers=2)
    with ProcessEvaluator(params, evaluate_object, workers=2) as parallel:
        parallel.warm_up()
        got = parallel.evaluate(tasks, on_trial=lambda i, t: seen.append(i))
        backwards = parallel.evaluate(tasks[::-1])
        plan = next_best_pose_search(
            objects.objects, rng=np.random.default_rng(7), params=params, evaluator=parallel
        )
    assert [_key(t) for t in got] == [_key(t) for t in expected]
    assert [_key(t) for t in backwards] == [_key(t) for t in expected[::-1]]
    assert sorted(seen) == sorted(i for i, task in enumerate(tasks) for _ in task.rotations)

    reference = next_best_pose_search(
        objects.objects, rng=np.random.default_rng(7), params=dataclasses.replace(params, workers=1)
    )
    assert plan.count >= 2  # a tower, not an empty plan
    assert plan.status == reference.status
    assert [(p.object_id, p.cost, tuple(p.pose.position)) for p in plan.placements] == [
        (p.object_id, p.cost, tuple(p.pose.position)) for p in reference.placements
    ]
    assert [(r.candidates, r.valid, r.best_cost, r.chosen, r.extra) for r in plan.trace] == [
        (r.candidates, r.valid, r.best_cost, r.chosen, r.extra) for r in reference.trace
    ]


def test_stackplan_plan_with_workers_writes_the_serial_plan(box_set, tmp_path):
    params = {"lambda_steps": 120, "valid_max_steps": 480, "cost_steps": 120, "n_samples": 2}
    serial = run_planner(box_set, planner="greedy", parameters=params, seed=3)
    out = tmp_path / "plan.json"
    flags = ["--planner", "greedy", "--param", "lambda_steps=120", "--param", "valid_max_steps=480"]
    flags += ["--param", "cost_steps=120"]
    command = ["plan", str(box_set.root), "--out", str(out), *flags, "--samples", "2"]
    assert main([*command, "--seed", "3", "--param", "workers=2", "--no-progress"]) == 0
    plan = load_plan(out)
    assert plan.parameters["workers"] == 2
    assert [(p.object_id, p.cost, tuple(p.pose.position)) for p in plan.placements] == [
        (p.object_id, p.cost, tuple(p.pose.position)) for p in serial.placements
    ]


def test_workers_are_checked():
    assert resolve_workers(3) == 3
    assert resolve_workers(0) >= 1
    assert type(resolve_workers(np.int64(2))) is int
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ParameterError, match="workers must be an integer >= 0"):
            resolve_workers(bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="workers must be an integer >= 0"):
        resolve_workers(-1)
    with pytest.raises(ParameterError, match="workers must be an integer >= 0"):
        PaperParams(workers=-2)
    with pytest.raises(ParameterError, match="early_stop must be true or false"):
        PaperParams(early_stop="yes")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="settle_steps must be an integer >= 1"):
        PaperParams(settle_steps=0)
    with pytest.raises(ParameterError, match="settle_speed_m_s must be a positive number"):
        PaperParams(settle_speed_m_s=0.0)
    with make_evaluator(PaperParams(), evaluate_object) as evaluator:
        assert isinstance(evaluator, SerialEvaluator)
        with pytest.raises(ParameterError, match="evaluator was made with other planner"):
            next_best_pose_search(
                [], rng=np.random.default_rng(0), params=FAST, evaluator=evaluator
            )


def test_the_paper_configuration_does_not_stop_early():
    params = PaperParams()
    assert params.early_stop is False and params.workers == 1


# -- doing less: the early stop ------------------------------------------------------------
EARLY_PAPER = dataclasses.replace(PaperParams(), early_stop=True)


def test_a_box_on_a_box_is_accepted_early_with_the_full_runs_cost(box_set):
    full = PaperParams()
    lower, upper = _gripping(box_set.objects[:2])
    results = {}
    for name, params in (("full", full), ("early", EARLY_PAPER)):
        with World(EARLY_SIM) as world:
            stack = _stack(world, [_box_level(lower)], params)
            with Candidate(world, upper) as candidate:
                pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=params)
                results[name] = evaluate_candidate(world, stack, candidate, pose, params=params)
    (full_valid, full_cost), (early_valid, early_cost) = results["full"], results["early"]
    assert full_valid.valid and early_valid.valid and early_valid.reason == "stable"
    assert early_valid.steps < full.lambda_steps / 3 < full_valid.steps
    assert early_valid.kinetic_energy_j < full.ke_stable_j
    assert full_cost.ending == "steps" and full_cost.steps == full.cost_steps
    assert early_cost.ending == "settled" and early_cost.steps < full.cost_steps
    assert early_cost.pose.position == pytest.approx(full_cost.pose.position, abs=1e-3)
    # resting centred, the box's support is its whole 10 x 10 cm face: cost beta1 / 0.01. The
    # engine's four manifold points wander over the face while the box rests, so the full run's
    # area at its last step can be smaller (never larger); the early stop reads it sooner.
    face = full.beta1 / 0.01
    assert early_cost.cost == pytest.approx(face, rel=0.01)
    assert face * 0.99 <= full_cost.cost < math.inf


def test_a_body_that_never_rests_on_three_points_fails_as_early_as_provable(make_set):
    ball = make_set({"ball": trimesh.creation.icosphere(2, radius=0.05)}).objects[0]
    verdicts = {}
    for name, params in (("full", FAST), ("early", dataclasses.replace(FAST, early_stop=True))):
        with World() as world:
            stack = _stack(world, [], params)
            with Candidate(world, ball) as candidate:
                pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=params)
                verdicts[name] = valid_pose(world, stack, candidate.body, pose, params=params)
    assert verdicts["full"].reason == verdicts["early"].reason == "step_cap"
    assert verdicts["full"].steps == FAST.valid_max_steps
    # the first step after which lambda contact steps no longer fit before the cap
    assert verdicts["early"].steps == FAST.valid_max_steps - FAST.lambda_steps + 1


def test_a_cube_sliding_off_a_wedge_fails_early_too(make_set):
    size = 0.1
    corners = [
        [0, 0, 0],
        [size, 0, 0],
        [0, 0, size],
        [0, size, 0],
        [size, size, 0],
        [0, size, size],
    ]
    objects = make_set(
        {
            "wedge": trimesh.convex.convex_hull(np.array(corners, dtype=float)),
            "cube": trimesh.creation.box([0.04, 0.04, 0.04]),
        }
    )
    wedge, cube = objects.get("wedge"), objects.get("cube")
    built = Pose.from_matrix(np.asarray(wedge.metadata["scan_from_object"], dtype=float))
    level = Level(wedge, built, SupportPolygon(np.zeros((0, 2))))
    reasons = []
    for params in (PaperParams(), EARLY_PAPER):
        with World() as world:
            stack = _stack(world, [level], params)
            with Candidate(world, cube) as candidate:
                pose = pose_above(world, stack, candidate.body, Rotation.identity(), params=params)
                reasons.append(valid_pose(world, stack, candidate.body, pose, params=params))
    assert [r.reason for r in reasons] == ["left_support", "left_support"]
    assert reasons[0] == reasons[1]  # the same step: nothing stops before it leaves


def test_a_box_that_falls_off_the_released_tower_costs_infinity_early(box_set):
    # a box dropped at the edge of a box below: the frozen tower holds it in the validity
    # test, the released one does not (it tips off onto the ground)
    lower, upper = box_set.objects[:2]
    params = dataclasses.replace(EARLY_PAPER, ground_half_width_m=0.5)
    with World() as world:
        stack = _stack(world, [_box_level(lower)], params)
        with Candidate(world, upper) as candidate:
            pose = Pose([0.09, 0.0, 0.0765], [0.0, 0.0, 0.0, 1.0])
            with world.snapshot():
                early = cost_pose(world, stack, candidate, pose, params=params)
            with world.snapshot():
                full = cost_pose(world, stack, candidate, pose, params=PaperParams())
    assert early.ending == "fell" and math.isinf(early.cost)
    assert early.steps < params.cost_steps
    assert math.isinf(full.cost)  # the paper's cost says the same after all its steps


def test_early_stop_picks_the_full_runs_boxes_tower(box_set):
    boxes = _gripping(box_set.objects)
    full = next_best_pose_search(
        boxes, rng=np.random.default_rng(0), params=FAST, simulation=EARLY_SIM
    )
    early = next_best_pose_search(
        boxes,
        rng=np.random.default_rng(0),
        params=dataclasses.replace(FAST, early_stop=True, settle_steps=30),
        simulation=EARLY_SIM,
    )
    assert early.count == full.count == 5
    heights = [p.pose.position[2] for p in early.placements]
    assert np.allclose(heights, 0.025 + 0.05 * np.arange(5), atol=2e-3)
    assert sum(r.extra["steps"] for r in early.trace) < sum(r.extra["steps"] for r in full.trace)


def test_early_stop_agrees_on_every_ground_candidate_of_generated_rocks(rock_set):
    # rocks dropped on the ground with the paper's parameters: clear-cut outcomes
    rng = np.random.default_rng(1)
    full, early = PaperParams(n_samples=2), dataclasses.replace(EARLY_PAPER, n_samples=2)
    tasks = [
        ObjectTask((), o, (sample_orientation(rng), sample_orientation(rng)))
        for o in _gripping(rock_set)
    ]
    with SerialEvaluator(full, evaluate_object, simulation=EARLY_SIM) as serial:
        expected = serial.evaluate(tasks)
    with SerialEvaluator(early, evaluate_object, simulation=EARLY_SIM) as serial:
        got = serial.evaluate(tasks)
    pairs = [(a, b) for x, y in zip(expected, got, strict=True) for a, b in zip(x, y, strict=True)]
    assert [bool(a.validity) for a, _ in pairs] == [bool(b.validity) for _, b in pairs]
    assert sum(b.validity.steps for _, b in pairs) < sum(a.validity.steps for a, _ in pairs)
    for a, b in pairs:
        if a.cost is not None and b.cost is not None and math.isfinite(a.cost.cost):
            assert b.cost.cost == pytest.approx(a.cost.cost, rel=0.05)
