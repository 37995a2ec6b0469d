"""Kept builds of a tower: a rewound build, and checks that place only the new top."""

from __future__ import annotations

import numpy as np

from stackplan.physics import SimParams
from stackplan.planning.chains import REBUILD_TRIES, TowerChains
from stackplan.verify import TowerBuild, VerifyParams, build_stands

NOISY = VerifyParams(noise_mm=2.0, noise_deg=1.0, trials=1)


def _chains(slots: int = 2) -> TowerChains:
    return TowerChains(
        nominal=VerifyParams(),
        noisy=NOISY,
        simulation=SimParams(),
        rest_speed_mm_s=1.0,
        slots=slots,
        rng=np.random.default_rng(0),
    )


def test_a_rewound_build_is_the_build_it_was_marked_at(box_set, box_stack_plan):
    boxes = list(box_set)
    plan = box_stack_plan([0.0, 0.0, 0.07])  # the third box hangs off and falls
    with TowerBuild(VerifyParams(), SimParams(), rest_speed_mm_s=1.0) as build:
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


def test_a_check_places_only_the_new_top_and_judges_it_like_a_build_from_the_ground_up(
    box_set, box_stack_plan
):
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.0, 0.0, 0.07])
    chains = _chains()
    try:
        for k in range(1, 4):
            chains.begin()
            tower = (*chains.tower, centred.placements[k - 1])
            assert chains.settled(tower, boxes[:k]) is not None
            assert chains.noisy_falls(tower, boxes[:k], trials=2, allowed=0) == 0
            chains.commit(tower, boxes[:k])
        placed = chains.placed
        # a fourth box on three: one object per chain (the nominal one and two noisy ones)
        chains.begin()
        good = (*chains.tower, centred.placements[3])
        assert chains.settled(good, boxes) is not None
        assert chains.noisy_falls(good, boxes, trials=2, allowed=0) == 0
        assert chains.placed - placed == 3 and chains.fallbacks == 0
        # the hanging fourth box falls on every chain, as it does from the ground up
        chains.begin()
        bad = (*chains.tower, hanging.placements[3])
        assert not build_stands(hanging.placements, boxes, VerifyParams(), SimParams())
        assert chains.settled(bad, boxes) is None
        assert chains.noisy_falls(bad, boxes, trials=2, allowed=1) is None
        # and the good one stands again on the rewound chains
        chains.begin()
        assert chains.noisy_falls(good, boxes, trials=2, allowed=0) == 0
    finally:
        chains.close()


def test_a_confirmation_goes_on_to_the_next_chains(box_set, box_stack_plan):
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0])
    chains = _chains(slots=3)
    try:
        chains.begin()
        base = (centred.placements[0],)
        assert chains.noisy_falls(base, boxes[:1], trials=1, allowed=0) == 0
        assert chains.noisy_falls(base, boxes[:1], trials=2, allowed=0, first=1) == 0
        assert all(chain.pending is not None for chain in chains.chains)
        chains.commit(base, boxes[:1])
        assert all(len(chain.marks) == 2 for chain in chains.chains)
        # a check that stops at its screening leaves the confirmation's chains as they were
        chains.begin()
        two = (*base, centred.placements[1])
        assert chains.noisy_falls(two, boxes[:2], trials=1, allowed=0) == 0
        assert [chain.pending is not None for chain in chains.chains] == [True, False, False]
        chains.commit(two, boxes[:2])
        assert [chain.build is not None for chain in chains.chains] == [True, False, False]
    finally:
        chains.close()


def test_a_chain_that_fell_is_built_again_and_a_popped_top_is_taken_off(box_set, box_stack_plan):
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.07, 0.0])
    chains = _chains(slots=1)
    try:
        chains.begin()
        base = (centred.placements[0],)
        assert chains.noisy_falls(base, boxes[:1], trials=1, allowed=0) == 0
        chains.commit(base, boxes[:1])
        # a second box that falls, committed anyway (a check that allows a fall): the chain
        # has no build of it, and is built again from the ground up when next needed
        chains.begin()
        fallen = (*base, hanging.placements[1])
        assert chains.noisy_falls(fallen, boxes[:2], trials=1, allowed=1) == 1
        chains.commit(fallen, boxes[:2])
        assert chains.chains[0].build is None
        chains.begin()
        three = (*fallen, centred.placements[2])
        placed = chains.placed
        assert chains.noisy_falls(three, boxes[:3], trials=1, allowed=1) == 1
        # its lower tower falls in every try, so the check falls back to a whole build
        assert chains.placed - placed == REBUILD_TRIES * 2 + 3 and chains.fallbacks == 1
        chains.pop()
        assert chains.tower == base
        chains.begin()
        two = (*base, centred.placements[1])
        assert chains.noisy_falls(two, boxes[:2], trials=1, allowed=0) == 0
    finally:
        chains.close()


def test_a_tower_that_does_not_follow_the_one_placed_is_built_from_the_ground_up(
    box_set, box_stack_plan
):
    boxes = list(box_set)
    plan = box_stack_plan([0.0, 0.0])
    chains = _chains(slots=1)
    try:
        chains.begin()
        assert chains.noisy_falls(plan.placements, boxes[:2], trials=1, allowed=0) == 0
        assert chains.fallbacks == 1 and chains.placed == 2
        # a noisy build from the ground up that stands gives its poses, as a kept one does
        rng = np.random.default_rng(1)
        poses = chains.check(chains.chains[0], plan.placements, boxes[:2], rng)
        assert poses is not None and len(poses) == 2
        assert abs(poses[1].position[2] - plan.placements[1].pose.position[2]) < 0.005
    finally:
        chains.close()


def test_the_planner_with_kept_builds_places_fewer_objects_for_the_same_boxes(
    make_set, monkeypatch
):
    import trimesh

    from stackplan.planning.api import run_planner
    from stackplan.planning.planfile import resolve_plan_objects
    from stackplan.verify import verify_plan

    sizes = {"b2": 0.12, "b0": 0.2, "b3": 0.08, "b1": 0.16}
    boxes = make_set({k: trimesh.creation.box([v, 0.9 * v, 0.04]) for k, v in sizes.items()})
    # test_verified_planner.py's short searches
    quick = dict(lambda_steps=120, valid_max_steps=480, cost_steps=120, n_samples=3)
    quick.update(resting_poses=2, resting_yaws=1)
    placed = []
    real_place = TowerBuild.place

    def counted(self, *args, **kwargs):
        placed.append(1)
        return real_place(self, *args, **kwargs)

    monkeypatch.setattr(TowerBuild, "place", counted)
    plans = {}
    counts = {}
    for chain_builds in (False, True):
        placed.clear()
        parameters = {**quick, "chain_builds": chain_builds}
        plans[chain_builds] = run_planner(boxes, planner="verified", parameters=parameters, seed=0)
        counts[chain_builds] = len(placed)
    kept = plans[True]
    assert kept.object_ids == plans[False].object_ids == ("b0", "b1", "b2", "b3")
    assert kept.extra["chain_builds"]["objects_placed"] <= counts[True] < counts[False]
    assert "chain_builds" not in plans[False].extra
    again = run_planner(
        boxes, planner="verified", parameters={**quick, "chain_builds": True}, seed=0
    )
    assert [p.pose.position.tolist() for p in kept.placements] == [
        p.pose.position.tolist() for p in again.placements
    ]
    assert verify_plan(kept, resolve_plan_objects(kept, boxes)).stands
