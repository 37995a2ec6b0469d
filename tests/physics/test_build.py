"""The tower build (:mod:`stackplan.physics.build`): partial towers, the rest exit, marks."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stackplan.physics.build import (
    FALLEN_FACTOR,
    BuildParams,
    TowerBuild,
    build_stands,
    placement_errors,
    rotation_deg,
)
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams, World


@pytest.fixture
def steps(monkeypatch) -> list[int]:
    """The steps every world simulates from now on, one entry per call."""
    counted: list[int] = []
    real_step = World.step

    def step(self, n=1):
        counted.append(n)
        real_step(self, n)

    monkeypatch.setattr(World, "step", step)
    return counted


def test_a_rewind_restores_the_speeds_measured_at_the_mark(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.03, 0.0])
    objects = [box_set.get(p.object_id) for p in plan.placements]
    with TowerBuild(BuildParams(), SimParams()) as build:
        build.place(plan.placements[0], objects[0])
        build.place(plan.placements[1], objects[1])
        marked = [m.final_speed_mm_s for m in build.result().motions]
        mark = build.mark()
        build.place(plan.placements[2], objects[2])
        build.hold()
        build.rewind(mark)
        assert [m.final_speed_mm_s for m in build.result().motions] == pytest.approx(marked)
        build.forget(mark)


def test_build_stands_judges_partial_towers_like_verify(box_set, box_stack_plan):
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.0, 0.07])
    params, sim = BuildParams(), SimParams()
    assert build_stands(centred.placements, boxes[:3], params, sim)
    assert not build_stands(hanging.placements, boxes[:3], params, sim)
    noisy = BuildParams(noise_mm=2.0, noise_deg=1.0, trials=1)
    errors = placement_errors(3, noisy, np.random.default_rng(0))
    assert build_stands(centred.placements, boxes[:3], noisy, sim, errors=errors)


def test_a_build_that_moves_on_at_rest_is_shorter_and_still_sees_a_fall(
    box_set, box_stack_plan, steps
):
    """The noisy screen's rest exit: a standing tower is judged standing in fewer steps, and
    a tower that falls is still judged fallen."""
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.0, 0.07])
    params, sim = BuildParams(), SimParams()
    assert build_stands(centred.placements, boxes[:3], params, sim)
    full = sum(steps)
    steps.clear()
    assert build_stands(centred.placements, boxes[:3], params, sim, rest_speed_mm_s=1.0)
    assert sum(steps) < 0.5 * full
    assert not build_stands(hanging.placements, boxes[:3], params, sim, rest_speed_mm_s=1.0)


def test_a_build_that_moves_on_at_rest_stops_settling_a_stone_that_has_fallen(
    box_set, box_stack_plan, steps
):
    """A box released far over the edge of the one below tumbles off: the screen stops its
    settling time once it is three times past the judge's limits, and judges it fallen, as the
    full time does."""
    boxes = list(box_set)
    hanging = box_stack_plan([0.0, 0.09])
    params, sim = BuildParams(), SimParams()
    verdicts = []
    for rest_speed_mm_s in (0.0, 1.0):
        with TowerBuild(params, sim, rest_speed_mm_s=rest_speed_mm_s) as build:
            assert build.place(hanging.placements[0], boxes[0])
            steps.clear()
            assert not build.place(hanging.placements[1], boxes[1])
            verdicts.append([m.failure is not None for m in build.result().motions])
        taken = sum(steps)
    assert verdicts == [[False, True], [False, True]]
    assert taken < 0.5 * build.settle_steps, taken


def test_a_rewound_build_is_the_build_it_was_marked_at(box_set, box_stack_plan):
    boxes = list(box_set)
    plan = box_stack_plan([0.0, 0.0, 0.07])  # the third box hangs off and falls
    with TowerBuild(BuildParams(), SimParams(), rest_speed_mm_s=1.0) as build:
        assert build.place(plan.placements[0], boxes[0])
        assert build.place(plan.placements[1], boxes[1])
        mark = build.mark()
        before = build.result()
        assert not build.place(plan.placements[2], boxes[2])
        assert len(build) == 3 and not build.stands()
        build.rewind(mark)
        assert len(build) == 2 and len(build.world.bodies) == 2
        after = build.result()
        assert build.stands()
        for a, b in zip(before.poses, after.poses, strict=True):
            np.testing.assert_allclose(a.position, b.position, atol=1e-9)
        assert [m.displacement_mm for m in after.motions] == [
            m.displacement_mm for m in before.motions
        ]
        # the rewound build goes on like any other: a centred third box stands
        centred = box_stack_plan([0.0, 0.0, 0.0])
        assert build.place(centred.placements[2], boxes[2]) and build.hold()


def test_the_fallen_stone_stop_reads_the_turn_as_the_judge_measures_it():
    """The screen's quaternion test of a turn past three times the judge's limit agrees with
    :func:`rotation_deg` on either side of the limit, about any axis."""
    rng = np.random.default_rng(3)
    params = BuildParams()
    limit = FALLEN_FACTOR * params.rotation_deg
    with TowerBuild(params, SimParams(), rest_speed_mm_s=1.0) as build:
        for _ in range(20):
            target = Pose.from_rotation(np.zeros(3), Rotation.random(random_state=rng))
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            build.targets = [target]
            for turn in (limit - 0.05, limit + 0.05):
                turned = Rotation.from_rotvec(np.radians(turn) * axis) * target.rotation
                pose = Pose.from_rotation(np.zeros(3), turned)
                assert build._fallen([pose]) == (
                    rotation_deg(pose.rotation, target.rotation) > limit
                )
            moved = Pose.from_rotation(np.array([0.0, 0.0, 0.031]), target.rotation)
            assert build._fallen([moved])  # 31 mm from its target: past 3 x 10 mm
