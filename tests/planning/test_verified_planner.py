"""The ``verified`` planner: the paper's candidates, judged by verify's build in the loop."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.physics import SimParams
from stackplan.planning.api import run_planner
from stackplan.planning.planfile import resolve_plan_objects
from stackplan.planning.registry import make_planner
from stackplan.planning.verified import FLAT_STONE, choose_stones, object_poses
from stackplan.verify import VerifyParams, build_stands, placement_errors, verify_plan

#: Short settling windows (the paper's logic), few samples: whole searches in seconds. Every
#: build of a check from the ground up, as the tests that count or patch those builds need
#: (the kept builds that flat stones get are tested in test_chains.py).
QUICK = {
    "lambda_steps": 120,
    "valid_max_steps": 480,
    "cost_steps": 120,
    "n_samples": 3,
    "resting_poses": 2,
    "resting_yaws": 1,
    "chain_builds": False,
}


@pytest.fixture
def shrinking_boxes(make_set):
    """Four boxes of decreasing size, listed out of order."""
    sizes = {"b2": 0.12, "b0": 0.2, "b3": 0.08, "b1": 0.16}
    return make_set({k: trimesh.creation.box([v, 0.9 * v, 0.04]) for k, v in sizes.items()})


def test_registered_with_the_paper_and_its_own_parameters_checked():
    planner = make_planner("verified", {"n_samples": 7, "checks": 3, "noise_trials": 0})
    assert planner.paper.n_samples == 7 and planner.check.checks == 3
    parameters = planner.parameters()
    assert parameters["n_samples"] == 7 and parameters["noise_trials"] == 0
    with pytest.raises(ParameterError, match=r"unknown parameter.*bogus"):
        make_planner("verified", {"bogus": 1})
    with pytest.raises(ParameterError, match="checks must be an integer >= 1, got 0"):
        make_planner("verified", {"checks": 0})
    with pytest.raises(ParameterError, match=r"min_standing must be a number in \[0, 1\], got 1"):
        make_planner("verified", {"min_standing": 1.5})
    with pytest.raises(ParameterError, match=r"confirm_standing must be a number in \[0, 1\]"):
        make_planner("verified", {"confirm_standing": -0.1})
    with pytest.raises(ParameterError, match="confirm_trials must be an integer >= 0"):
        make_planner("verified", {"confirm_trials": 2.5})
    with pytest.raises(ParameterError, match="noise_mm must be None or a number >= 0, got 'abc'"):
        make_planner("verified", {"noise_mm": "abc"})
    with pytest.raises(ParameterError, match="rest_speed_mm_s must be a number >= 0"):
        make_planner("verified", {"rest_speed_mm_s": -1.0})


def test_the_thorough_preset_widens_the_search_and_yields_to_given_parameters(shrinking_boxes):
    default, thorough = make_planner("verified"), make_planner("verified-thorough")
    assert (default.name, thorough.name) == ("verified", "verified-thorough")
    assert thorough.paper.n_samples == 3 * default.paper.n_samples
    assert thorough.check.checks == 2 * default.check.checks
    assert thorough.check.resting_yaws == 2 * default.check.resting_yaws
    assert thorough.check.backtracks == 16 and default.check.backtracks is None
    assert thorough.paper.early_stop and thorough.check.noise_trials == default.check.noise_trials
    given = make_planner("verified-thorough", {"checks": 3, "early_stop": False})
    assert given.check.checks == 3 and given.check.backtracks == 16 and not given.paper.early_stop
    plan = run_planner(
        shrinking_boxes, planner="verified-thorough", parameters={**QUICK, "checks": 2}, seed=0
    )
    assert plan.planner == "verified-thorough" and plan.parameters["backtracks"] == 16
    assert plan.object_ids == ("b0", "b1", "b2", "b3")


def test_boxes_of_decreasing_size_stack_largest_first(shrinking_boxes):
    plan = run_planner(shrinking_boxes, planner="verified", parameters=QUICK, seed=0)
    assert plan.object_ids == ("b0", "b1", "b2", "b3")
    assert plan.status.value == "all_placed"
    # the resting poses put every box flat: the tower is four thicknesses tall
    assert plan.height_m == pytest.approx(0.16, abs=3e-3)
    report = verify_plan(
        plan,
        resolve_plan_objects(plan, shrinking_boxes),
        VerifyParams(noise_mm=2.0, noise_deg=2.0, trials=5),
        rng=0,
    )
    assert report.stands and report.standing_rate == 1.0


def test_a_plan_stands_in_verify_by_construction(rock_set):
    plan = run_planner(rock_set, planner="verified", parameters=QUICK, seed=3)
    assert plan.count >= 1
    report = verify_plan(plan, resolve_plan_objects(plan, rock_set))
    assert report.stands
    for step in plan.placements:
        assert step.extra["checked"] >= 1


def test_same_seed_same_plan(shrinking_boxes):
    a = run_planner(shrinking_boxes, planner="verified", parameters=QUICK, seed=4)
    b = run_planner(shrinking_boxes, planner="verified", parameters=QUICK, seed=4)
    assert a.object_ids == b.object_ids and a.count >= 2
    for x, y in zip(a.placements, b.placements, strict=True):
        np.testing.assert_array_equal(x.pose.position, y.pose.position)
        np.testing.assert_array_equal(x.pose.quaternion_xyzw, y.pose.quaternion_xyzw)
        assert x.cost == y.cost


def test_nothing_is_placed_that_the_tower_check_refuses(shrinking_boxes, monkeypatch):
    import stackplan.verify

    calls = []

    def refuse(placements, *args, **kwargs):
        calls.append(len(placements))
        return False

    monkeypatch.setattr(stackplan.verify, "build_stands", refuse)
    plan = run_planner(
        shrinking_boxes, planner="verified", parameters={**QUICK, "checks": 3}, seed=0
    )
    assert plan.count == 0 and plan.status.value == "no_valid_candidate"
    assert calls == [1, 1, 1]  # the three best candidates of the first layer, then it gives up
    assert plan.trace[0].extra["checked"] == 3


def test_a_dead_end_is_undone_and_the_layer_below_tries_another_object(
    shrinking_boxes, monkeypatch
):
    import stackplan.verify

    real = stackplan.verify.build_stands

    def nothing_on_b0(placements, *args, **kwargs):
        # pretend no tower with the largest box at its base can carry anything
        if len(placements) >= 2 and placements[0].object_id == "b0":
            return False
        return real(placements, *args, **kwargs)

    monkeypatch.setattr(stackplan.verify, "build_stands", nothing_on_b0)
    greedy = run_planner(
        shrinking_boxes, planner="verified", parameters={**QUICK, "backtracks": 0}, seed=0
    )
    assert greedy.object_ids == ("b0",)
    searched = run_planner(shrinking_boxes, planner="verified", parameters=QUICK, seed=0)
    assert searched.object_ids[0] != "b0" and searched.count >= 2
    revisits = [r for r in searched.trace if r.extra["revisit"]]
    assert revisits and revisits[0].layer == 0


def test_a_dead_layer_draws_its_candidates_again_before_it_gives_up(shrinking_boxes, monkeypatch):
    import stackplan.verify

    real = stackplan.verify.settled_poses
    towers_of_two = []

    def the_first_two_towers_of_two_fall(placements, *args, **kwargs):
        # the first two towers of two checked fall in their nominal build, whatever they are
        if len(placements) == 2:
            towers_of_two.append(placements[-1].object_id)
            if len(towers_of_two) <= 2:
                return None
        return real(placements, *args, **kwargs)

    monkeypatch.setattr(stackplan.verify, "settled_poses", the_first_two_towers_of_two_fall)
    quick = {**QUICK, "checks": 1, "backtracks": 0, "stones": "rocks"}
    counts, layer_one_draws = [], []
    for resample in (0, 1, 2):
        towers_of_two.clear()
        plan = run_planner(
            shrinking_boxes,
            planner="verified",
            parameters={**quick, "resample": resample},
            seed=0,
        )
        counts.append(plan.count)
        layer_one_draws.append([r.extra["draw"] for r in plan.trace if r.layer == 1])
    # one check per draw: the third draw's tower of two is the first that stands
    assert counts[0] == counts[1] == 1 and counts[2] >= 2
    assert layer_one_draws == [[0], [0, 1], [0, 1, 2]]
    with pytest.raises(ParameterError, match="resample must be an integer >= 0, got -1"):
        make_planner("verified", {"resample": -1})


def test_confirmation_drops_the_top_until_the_tower_stands_under_noise(
    shrinking_boxes, monkeypatch
):
    import stackplan.verify

    real = stackplan.verify.build_stands
    noisy_heights = []

    def fragile_above_two(placements, *args, errors=None, **kwargs):
        # pretend a tower of three or more falls in every noisy build
        if errors is not None:
            noisy_heights.append(len(placements))
            return len(placements) <= 2
        return real(placements, *args, **kwargs)

    monkeypatch.setattr(stackplan.verify, "build_stands", fragile_above_two)
    # the final confirmation, not the one at each check that flat stones (boxes) get
    quick = {**QUICK, "noise_trials": 0, "confirm_trials": 0, "confirm_each": False}
    unconfirmed = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert unconfirmed.count == 4 and not noisy_heights
    confirmed = run_planner(
        shrinking_boxes,
        planner="verified",
        parameters={**quick, "confirm_trials": 5, "confirm_standing": 0.8},
        seed=0,
    )
    assert confirmed.object_ids == unconfirmed.object_ids[:2]
    assert unconfirmed.status.value == "all_placed"
    assert confirmed.status.value == "no_valid_candidate"
    # one failure is allowed of five: each too tall tower is built twice, the last five times
    assert noisy_heights == [4, 4, 3, 3, 2, 2, 2, 2, 2]
    top = unconfirmed.object_ids
    assert confirmed.extra["confirmation"] == {
        "searched": 4,
        "dropped": [
            {"object": top[3], "objects": 4, "failed": "noisy"},
            {"object": top[2], "objects": 3, "failed": "noisy"},
        ],
        "others": [],  # no other tower was placed
    }
    assert unconfirmed.extra["confirmation"] == {"searched": 4, "dropped": [], "others": []}


def test_when_the_tallest_tower_fails_its_confirmation_another_found_may_stand(
    shrinking_boxes, monkeypatch
):
    import stackplan.verify

    real_build, real_settle = stackplan.verify.build_stands, stackplan.verify.settled_poses

    def nothing_stands_on_two(placements, *args, **kwargs):
        # no tower of three stands: every search ends in dead ends at the third layer
        return None if len(placements) >= 3 else real_settle(placements, *args, **kwargs)

    def b1_on_top_tips(placements, *args, errors=None, **kwargs):
        # a tower of two topped by b1 falls in every noisy build
        if errors is not None and len(placements) == 2 and placements[1].object_id == "b1":
            return False
        return real_build(placements, *args, errors=errors, **kwargs)

    monkeypatch.setattr(stackplan.verify, "settled_poses", nothing_stands_on_two)
    monkeypatch.setattr(stackplan.verify, "build_stands", b1_on_top_tips)
    # no noisy builds in the checks: the confirmation at the end is the first to see b1 tip
    quick = {**QUICK, "stones": "rocks", "noise_trials": 0, "backtracks": 2}
    alone = run_planner(
        shrinking_boxes,
        planner="verified",
        parameters={**quick, "confirm_others": False},
        seed=0,
    )
    found = [r.chosen for r in alone.trace if r.layer == 1 and r.chosen]
    assert found[0] == "b1" and len(found) == 3  # three towers of two found, b1's first
    assert alone.count == 1 and alone.extra["confirmation"]["dropped"][0]["object"] == "b1"
    others = run_planner(
        shrinking_boxes,
        planner="verified",
        parameters={**quick, "confirm_others": True},
        seed=0,
    )
    assert others.object_ids == (alone.object_ids[0], found[1])
    assert others.extra["confirmation"]["others"] == [
        {"objects": [alone.object_ids[0], found[1]], "stood": 2}
    ]
    assert others.extra["confirmation"]["searched"] == alone.extra["confirmation"]["searched"] == 2
    assert others.status.value == "no_valid_candidate"


def test_a_base_that_fails_its_confirmation_is_not_the_base(shrinking_boxes, monkeypatch):
    """The confirmation never drops the last object; with ``confirm_base`` a base that passes
    the layer's noisy builds but not the confirmation's share is refused when it is checked."""
    import stackplan.verify

    real = stackplan.verify.build_stands
    b0_builds = []

    def b0_tips_now_and_then(placements, *args, errors=None, **kwargs):
        # b0 alone, in any pose, falls in the 5th and 6th of every ten noisy builds: it passes
        # a layer's four and fails the confirmation's share (at most one of ten may fall)
        if errors is not None and len(placements) == 1 and placements[0].object_id == "b0":
            b0_builds.append(1)
            return len(b0_builds) % 10 not in (5, 6)
        return real(placements, *args, errors=errors, **kwargs)

    monkeypatch.setattr(stackplan.verify, "build_stands", b0_tips_now_and_then)
    quick = {**QUICK, "checks": 8}  # more than b0's 5 candidates
    unconfirmed = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert unconfirmed.object_ids[0] == "b0" and len(b0_builds) == 4
    b0_builds.clear()
    confirmed = run_planner(
        shrinking_boxes,
        planner="verified",
        parameters={**quick, "confirm_base": True},
        seed=0,
    )
    assert confirmed.count >= 1 and confirmed.object_ids[0] != "b0"
    # each check of b0: four builds, then the confirmation's until its second failure
    assert len(b0_builds) % 10 == 6


def test_build_stands_judges_partial_towers_like_verify(box_set, box_stack_plan):
    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.0, 0.07])
    params, sim = VerifyParams(), SimParams()
    assert build_stands(centred.placements, boxes[:3], params, sim)
    assert not build_stands(hanging.placements, boxes[:3], params, sim)
    noisy = VerifyParams(noise_mm=2.0, noise_deg=1.0, trials=1)
    errors = placement_errors(3, noisy, np.random.default_rng(0))
    assert build_stands(centred.placements, boxes[:3], noisy, sim, errors=errors)


def test_a_build_that_moves_on_at_rest_is_shorter_and_still_sees_a_fall(
    box_set, box_stack_plan, monkeypatch
):
    """The noisy screen's rest exit: a standing tower is judged standing in fewer steps, and
    a tower that falls is still judged fallen."""
    from stackplan.physics.world import World

    boxes = list(box_set)
    centred = box_stack_plan([0.0, 0.0, 0.0])
    hanging = box_stack_plan([0.0, 0.0, 0.07])
    params, sim = VerifyParams(), SimParams()
    steps = []
    real_step = World.step

    def counted(self, n=1):
        steps.append(n)
        real_step(self, n)

    monkeypatch.setattr(World, "step", counted)
    assert build_stands(centred.placements, boxes[:3], params, sim)
    full = sum(steps)
    steps.clear()
    assert build_stands(centred.placements, boxes[:3], params, sim, rest_speed_mm_s=1.0)
    assert sum(steps) < 0.5 * full
    assert not build_stands(hanging.placements, boxes[:3], params, sim, rest_speed_mm_s=1.0)


def test_on_target_keeps_a_pose_relative_to_the_object_below():
    from scipy.spatial.transform import Rotation

    from stackplan.physics.pose import Pose
    from stackplan.planning.verified import on_target

    planned = Pose.from_rotation([0.0, 0.0, 0.05], Rotation.identity())
    candidate = Pose.from_rotation([0.01, 0.0, 0.15], Rotation.from_euler("z", 30, degrees=True))
    # the object below rests 3 mm lower and turned 90 degrees about z from where it was planned
    target = Pose.from_rotation([0.0, 0.0, 0.047], Rotation.from_euler("z", 90, degrees=True))
    moved = on_target(candidate, planned, target)
    np.testing.assert_allclose(moved.position, [0.0, 0.01, 0.147], atol=1e-12)
    turn = moved.rotation * candidate.rotation.inv()
    assert np.degrees(turn.magnitude()) == pytest.approx(90.0)
    same = on_target(candidate, planned, planned)
    np.testing.assert_allclose(same.matrix(), candidate.matrix(), atol=1e-12)


def test_retargeted_plans_rest_where_verify_builds_them(rock_set):
    """With ``retarget`` every target is where verify's nominal build leaves the object; the
    frozen-tower poses it replaced were millimetres away in the tower as built."""
    quick = {**QUICK, "noise_trials": 0, "confirm_trials": 0}
    plan = run_planner(rock_set, planner="verified", parameters={**quick, "retarget": True}, seed=3)
    assert plan.count >= 2
    report = verify_plan(plan, resolve_plan_objects(plan, rock_set))
    assert report.stands
    offsets = [m.offset_from_plan_mm for m in report.objects]
    assert max(offsets) < 1.0
    moved = [step.extra["retarget_mm"] for step in plan.placements]
    assert max(moved) > 0.5  # the frozen poses were not where the objects rest
    kept = run_planner(rock_set, planner="verified", parameters=quick, seed=3)
    assert all("retarget_mm" not in step.extra for step in kept.placements)
    kept_report = verify_plan(kept, resolve_plan_objects(kept, rock_set))
    assert max(m.offset_from_plan_mm for m in kept_report.objects) > 2 * max(offsets)


def test_retarget_must_be_a_switch():
    with pytest.raises(ParameterError, match="confirm_base must be true or false, got 'no'"):
        make_planner("verified", {"confirm_base": "no"})
    with pytest.raises(ParameterError, match="retarget must be true, false or None, got 1"):
        make_planner("verified", {"retarget": 1})


def test_auto_takes_boxes_for_flat_stones_and_balls_for_rocks(shrinking_boxes, make_set):
    planner = make_planner("verified", {})
    poses = object_poses(shrinking_boxes.objects)
    kind, record = choose_stones(shrinking_boxes.objects, planner.check, poses)
    assert kind == "flat" and record["flat_objects"] == ["b0", "b1", "b2", "b3"]
    balls = make_set({f"s{i}": trimesh.creation.icosphere(2, 0.03 + 0.01 * i) for i in range(3)})
    kind, record = choose_stones(balls.objects, planner.check, object_poses(balls.objects))
    assert kind == "rocks" and record["flat_objects"] == []
    assert all(v < FLAT_STONE for v in record["flatness"].values())
    forced = make_planner("verified", {"stones": "rocks"}).check
    assert choose_stones(shrinking_boxes.objects, forced, poses)[0] == "rocks"


def test_the_kind_of_stone_sets_only_the_parameters_left_unset():
    check = make_planner("verified", {"size_weight": 1.0}).check
    flat = check.for_stones("flat")
    assert (flat.size_weight, flat.offset_radius, flat.retarget) == (1.0, 0.0, True)
    assert (flat.level, flat.confirm_each, flat.chain_builds) == ("yaw", True, True)
    rocks = check.for_stones("rocks")
    assert (rocks.size_weight, rocks.offset_radius, rocks.retarget) == (1.0, 0.5, False)
    assert (rocks.level, rocks.confirm_each, rocks.chain_builds) == ("off", False, False)
    # the checks' placement errors: a wider margin for flat stones, whose kept builds draw the
    # lower tower's errors once
    assert (flat.noise_mm, flat.noise_deg, rocks.noise_mm, rocks.noise_deg) == (3, 3, 2.5, 2.5)
    given = make_planner("verified", {"noise_mm": 1.0}).check.for_stones("flat")
    assert (given.noise_mm, given.noise_deg) == (1.0, 3.0)
    assert make_planner("verified", {"level": "off"}).check.for_stones("flat").level == "off"
    with pytest.raises(ParameterError, match="stones must be 'auto', 'rocks' or 'flat'"):
        make_planner("verified", {"stones": "slabs"})
    with pytest.raises(ParameterError, match="offset_radius must be None or a number >= 0"):
        make_planner("verified", {"offset_radius": -1})


def test_a_flat_set_is_planned_with_the_flat_settings_and_the_plan_says_so(shrinking_boxes):
    quick = {**QUICK, "noise_trials": 0, "confirm_trials": 0}
    plan = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert plan.extra["stones"]["stones"] == "auto"
    assert plan.extra["stones"]["kind"] == "flat"
    assert plan.parameters["stones"] == "auto" and plan.parameters["retarget"] is None
    # what the unset parameters took, and only those
    assert plan.extra["stones"]["set"]["retarget"] is True
    assert plan.extra["stones"]["set"]["noise_mm"] == 3.0
    assert "chain_builds" not in plan.extra["stones"]["set"]
    # re-targeting is on: the steps record how far their targets moved
    assert plan.count >= 2 and all("retarget_mm" in step.extra for step in plan.placements)
    for given in ({"stones": "rocks"}, {"retarget": False}):
        other = run_planner(
            shrinking_boxes, planner="verified", parameters={**quick, **given}, seed=0
        )
        assert not any("retarget_mm" in step.extra for step in other.placements)


def _same_plan(a, b) -> None:
    assert a.object_ids == b.object_ids
    for x, y in zip(a.placements, b.placements, strict=True):
        np.testing.assert_array_equal(x.pose.position, y.pose.position)
        np.testing.assert_array_equal(x.pose.quaternion_xyzw, y.pose.quaternion_xyzw)


@pytest.mark.parametrize("stones", ["flat", "rocks"])
def test_pruning_gives_the_plan_of_every_candidate_with_less_physics(shrinking_boxes, stones):
    params = {**QUICK, "stones": stones}
    pruned = run_planner(shrinking_boxes, planner="verified", parameters=params, seed=1)
    full = run_planner(
        shrinking_boxes, planner="verified", parameters={**params, "prune": False}, seed=1
    )
    assert pruned.count >= 3
    _same_plan(pruned, full)
    evaluated = sum(r.candidates for r in pruned.trace)
    assert evaluated < sum(r.candidates for r in full.trace)
    assert sum(r.extra["pruned"] for r in pruned.trace) > 0
    assert all(r.extra["pruned"] == 0 for r in full.trace)
    # every evaluated candidate ranked at or above its object's bound
    assert not any("below bound" in r.extra["outcomes"] for r in pruned.trace)


def test_pruning_on_rocks_gives_the_same_plan(rock_set):
    pruned = run_planner(rock_set, planner="verified", parameters=QUICK, seed=3)
    full = run_planner(rock_set, planner="verified", parameters={**QUICK, "prune": False}, seed=3)
    _same_plan(pruned, full)
    assert not any("below bound" in r.extra["outcomes"] for r in pruned.trace)


def test_a_bound_that_a_candidate_beats_is_reported(shrinking_boxes, monkeypatch, caplog):
    import stackplan.planning.verified as verified

    # a headroom far too small: bounds far above the real ranks
    monkeypatch.setattr(verified, "AREA_HEADROOM", 0.01)
    plan = run_planner(shrinking_boxes, planner="verified", parameters=QUICK, seed=1)
    assert sum(r.extra["outcomes"].get("below bound", 0) for r in plan.trace) > 0
    assert "ranks below its bound" in caplog.text


def test_prune_must_be_a_switch():
    with pytest.raises(ParameterError, match="prune must be true or false, got 1"):
        make_planner("verified", {"prune": 1})


def test_retargeted_towers_get_verifys_full_build_only_when_they_would_be_placed(
    shrinking_boxes, monkeypatch
):
    """With ``retarget`` the search checks towers with builds that move on at rest; verify's
    nominal build (full times) runs on a tower that has passed its noisy builds (then on the
    planned poses if it falls), and on the final tower. Without it, on a tower that has
    passed its noisy builds too."""
    import stackplan.verify

    real_settled, real_build = stackplan.verify.settled_poses, stackplan.verify.build_stands
    full_builds, noisy = [], {"fail_from": 99}

    def three_fall_in_full_times(placements, objects, params, simulation, *, rest_speed_mm_s=0.0):
        if not rest_speed_mm_s:
            full_builds.append(len(placements))
            if len(placements) >= 3:
                return None  # pretend three boxes slide off once given verify's full times
        return real_settled(
            placements, objects, params, simulation, rest_speed_mm_s=rest_speed_mm_s
        )

    def noisy_builds(placements, *args, errors=None, **kwargs):
        if errors is not None and len(placements) >= noisy["fail_from"]:
            return False
        return real_build(placements, *args, errors=errors, **kwargs)

    monkeypatch.setattr(stackplan.verify, "settled_poses", three_fall_in_full_times)
    monkeypatch.setattr(stackplan.verify, "build_stands", noisy_builds)
    quick = {**QUICK, "retarget": True, "noise_trials": 1, "min_standing": 1.0}
    quick.update(confirm_trials=0, confirm_each=False)  # the final tower's full build
    plan = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert plan.object_ids == ("b0", "b1")  # every third box is refused in the search
    assert plan.extra["confirmation"] == {"searched": 2, "dropped": [], "others": []}
    threes = [n for n in full_builds if n == 3]
    assert threes and len(threes) % 2 == 0  # the re-targeted tower, then the planned poses
    assert full_builds[-1] == 2  # the final tower
    # a tower that fails its noisy builds never gets the full build
    full_builds.clear()
    noisy["fail_from"] = 2
    base_only = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert base_only.object_ids == ("b0",)
    assert max(full_builds) == 1
    # without retarget too: a checked tower gets the full build after its noisy builds
    full_builds.clear()
    base_only = run_planner(
        shrinking_boxes, planner="verified", parameters={**quick, "retarget": False}, seed=0
    )
    assert base_only.object_ids == ("b0",) and max(full_builds) == 1
    full_builds.clear()
    noisy["fail_from"] = 99
    kept = run_planner(
        shrinking_boxes, planner="verified", parameters={**quick, "retarget": False}, seed=0
    )
    assert kept.count == 2 and max(full_builds) == 3


def test_the_confirmation_drops_a_retargeted_top_that_falls_in_verifys_build(
    shrinking_boxes, monkeypatch
):
    """The final tower's full build can still fail where the search's did not (its lower
    objects re-targeted since): the top goes, and the plan says why."""
    import stackplan.verify

    real = stackplan.verify.settled_poses
    calls = {"n": 0}

    def last_full_build_of_four_falls(
        placements, objects, params, simulation, *, rest_speed_mm_s=0.0
    ):
        if not rest_speed_mm_s and len(placements) == 4:
            calls["n"] += 1
            if calls["n"] > 1:
                return None  # the search's build of four stood, the confirmation's falls
        return real(placements, objects, params, simulation, rest_speed_mm_s=rest_speed_mm_s)

    monkeypatch.setattr(stackplan.verify, "settled_poses", last_full_build_of_four_falls)
    quick = {**QUICK, "retarget": True, "noise_trials": 0, "confirm_trials": 0}
    quick["confirm_each"] = False  # with it, the final tower is the checked one, not rebuilt
    plan = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert plan.count == 3 and calls["n"] == 2
    assert plan.status.value == "no_valid_candidate"
    assert [(d["objects"], d["failed"]) for d in plan.extra["confirmation"]["dropped"]] == [
        (4, "nominal")
    ]


def tapered_slab(size: float = 0.1, thickness: float = 0.02, taper_deg: float = 8.0):
    """A square slab whose top rises by ``taper_deg`` across it: a flat base, a tilted top."""
    half, rise = size / 2.0, size * np.tan(np.radians(taper_deg))
    corners = [(x, y) for x in (-half, half) for y in (-half, half)]
    bottom = [(x, y, 0.0) for x, y in corners]
    top = [(x, y, thickness + rise * (x + half) / size) for x, y in corners]
    return trimesh.convex.convex_hull(np.array(bottom + top))


def test_the_leveling_yaw_turns_a_wedge_against_the_tilt_below():
    from scipy.spatial.transform import Rotation

    from stackplan.planning.verified import leveling_yaw

    tilted = Rotation.from_euler("x", 10.0, degrees=True).apply([0.0, 0.0, 1.0])
    yaw = leveling_yaw(tilted, tilted)
    assert np.degrees(yaw) == pytest.approx(180.0)
    # laid on the tilted top, the wedge turned half round has a level top
    lay = Rotation.from_euler("x", 10.0, degrees=True)
    assert (lay * Rotation.from_euler("z", yaw)).apply(tilted)[2] == pytest.approx(1.0)
    assert (lay * Rotation.from_euler("z", 0.0)).apply(tilted)[2] < np.cos(np.radians(19.0))
    # on a level top the wedge's own tilt cannot be taken out: any yaw is as good, and the
    # planner keeps its random one
    assert leveling_yaw(np.array([0.0, 0.0, 1.0]), tilted) is None


def _top_tilts_deg(plan, object_set) -> list[float]:
    from stackplan.planning.resting import top_patch

    tilts = []
    for step in plan.placements:
        hull = object_set.get(step.object_id).load_mesh().convex_hull.vertices
        tilts.append(float(np.degrees(top_patch(step.pose.rotation.apply(hull)).tilt_rad)))
    return tilts


def test_leveled_tapered_slabs_keep_the_top_level(make_set):
    """Four slabs that each taper by 8 degrees: turned against the tilt below, every other one
    cancels the taper, and the tower's top stays within a few degrees of level."""
    slabs = make_set({f"t{i}": tapered_slab(0.1 - 0.01 * i) for i in range(4)})
    quick = {**QUICK, "noise_trials": 0, "confirm_trials": 0, "level": "yaw"}
    plan = run_planner(slabs, planner="verified", parameters=quick, seed=0)
    assert plan.count == 4
    tilts = _top_tilts_deg(plan, slabs)
    assert tilts[0] == pytest.approx(8.0, abs=1.0)  # the base lies flat: its top tapers
    assert max(tilts[1::2]) < 3.0  # the second and fourth cancel the taper below
    assert max(tilts) < 11.0
    unleveled = run_planner(slabs, planner="verified", parameters={**quick, "level": "off"}, seed=0)
    assert max(_top_tilts_deg(unleveled, slabs)[1::2]) > 3.0  # random yaws: the tilts add up
    with pytest.raises(ParameterError, match="level must be 'off' or 'yaw', got 'up'"):
        make_planner("verified", {"level": "up"})


def test_confirm_each_refuses_a_tower_that_fails_the_confirmation_when_it_is_checked(
    shrinking_boxes, monkeypatch
):
    import stackplan.verify

    real = stackplan.verify.build_stands
    builds: dict[tuple, int] = {}

    def tall_towers_tip_now_and_then(placements, *args, errors=None, **kwargs):
        # a tower of three or more falls in its 5th and 6th noisy builds: it passes a layer's
        # four and fails a confirmation of ten that allows one fall
        if errors is not None and len(placements) >= 3:
            key = (*(p.object_id for p in placements), *placements[-1].pose.position.round(6))
            builds[key] = builds.get(key, 0) + 1
            return builds[key] not in (5, 6)
        return real(placements, *args, errors=errors, **kwargs)

    monkeypatch.setattr(stackplan.verify, "build_stands", tall_towers_tip_now_and_then)
    at_the_end = run_planner(
        shrinking_boxes, planner="verified", parameters={**QUICK, "confirm_each": False}, seed=0
    )
    assert at_the_end.count == 2
    assert at_the_end.extra["confirmation"]["searched"] >= 3  # dropped by the confirmation
    builds.clear()
    each = run_planner(
        shrinking_boxes, planner="verified", parameters={**QUICK, "confirm_each": True}, seed=0
    )
    assert each.count == 2
    # refused when checked: four builds, then the confirmation's until the second fall
    assert builds and set(builds.values()) == {6}
    assert each.extra["confirmation"] == {"searched": 2, "dropped": [], "others": []}
    assert sum(r.extra["checked"] for r in each.trace if r.layer == 2) >= 1


def test_reconfirm_builds_the_final_tower_from_the_ground_up_after_kept_builds(
    shrinking_boxes, monkeypatch
):
    """Kept builds confirm each tower on the chains' noisy instances of the lower tower; with
    ``reconfirm`` the final tower is built again from the ground up, every error drawn anew,
    and its top dropped while it falls there."""
    import stackplan.verify

    real = stackplan.verify.build_stands
    ground_up: list[int] = []

    def three_fall_from_the_ground(placements, *args, errors=None, **kwargs):
        # the kept builds never come here; a noisy build from the ground up of three falls
        if errors is not None:
            ground_up.append(len(placements))
            if len(placements) >= 3:
                return False
        return real(placements, *args, errors=errors, **kwargs)

    monkeypatch.setattr(stackplan.verify, "build_stands", three_fall_from_the_ground)
    flat = {**QUICK, "chain_builds": True, "confirm_each": True, "retarget": True}
    kept = run_planner(
        shrinking_boxes, planner="verified", parameters={**flat, "reconfirm": False}, seed=0
    )
    assert kept.count >= 3 and not ground_up  # the chains passed it, nothing else built it
    again = run_planner(shrinking_boxes, planner="verified", parameters=flat, seed=0)
    assert again.count == 2
    assert ground_up[0] == kept.count  # the searched tower, built from the ground up
    confirmation = again.extra["confirmation"]
    assert confirmation["searched"] == kept.count
    assert [d["failed"] for d in confirmation["dropped"]] == ["noisy"] * (kept.count - 2)


def test_reconfirm_must_be_a_switch():
    with pytest.raises(ParameterError, match="reconfirm must be true or false, got 'yes'"):
        make_planner("verified", {"reconfirm": "yes"})


def test_confirm_upto_confirms_the_short_towers_when_they_are_checked(shrinking_boxes, monkeypatch):
    import stackplan.verify

    real = stackplan.verify.build_stands
    builds: dict[tuple, int] = {}

    def towers_of_three_tip_now_and_then(placements, *args, errors=None, **kwargs):
        # every noisy build is counted; a tower of three falls in its 5th and 6th: it passes
        # a layer's four builds and fails a confirmation of ten that allows one fall
        if errors is not None:
            key = (*(p.object_id for p in placements), *placements[-1].pose.position.round(6))
            builds[key] = builds.get(key, 0) + 1
            if len(placements) == 3 and builds[key] in (5, 6):
                return False
        return real(placements, *args, errors=errors, **kwargs)

    def most_builds(height: int) -> int:
        return max(n for key, n in builds.items() if len(key) == height + 3)

    monkeypatch.setattr(stackplan.verify, "build_stands", towers_of_three_tip_now_and_then)
    quick = {**QUICK, "stones": "rocks"}
    plain = run_planner(shrinking_boxes, planner="verified", parameters=quick, seed=0)
    assert plain.count == 4 and most_builds(2) == 4  # the towers of two: four builds each
    builds.clear()
    two = run_planner(
        shrinking_boxes, planner="verified", parameters={**quick, "confirm_upto": 2}, seed=0
    )
    assert two.count == 4
    assert most_builds(2) == 10  # confirmed when checked
    assert most_builds(3) == 4  # not: the final confirmation builds the tower of four only
    builds.clear()
    three = run_planner(
        shrinking_boxes, planner="verified", parameters={**quick, "confirm_upto": 3}, seed=0
    )
    assert three.count == 2  # every tower of three refused when checked
    assert {n for key, n in builds.items() if len(key) == 6} == {6}
    with pytest.raises(ParameterError, match="confirm_upto must be an integer >= 0, got -1"):
        make_planner("verified", {"confirm_upto": -1})
