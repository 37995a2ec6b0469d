import dataclasses
import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.errors import ParameterError, PlanFileError
from stackplan.physics import Pose
from stackplan.physics.build import (
    SPEED_WINDOW_S,
    BuildParams,
    TowerBuild,
    placement_errors,
)
from stackplan.physics.world import SimParams
from stackplan.planfile import Placement
from stackplan.planning.resting import resting_poses
from stackplan.verify import simulation_from_plan, verify_plan

NOISE = BuildParams(noise_mm=2.0, noise_deg=1.0, trials=6)


def objects_of(plan, object_set):
    return [object_set.get(i) for i in plan.object_ids]


def test_a_plain_box_stack_stands_and_nobody_moves(box_set, box_stack_plan):
    plan = box_stack_plan([0.0] * 5)
    report = verify_plan(plan, objects_of(plan, box_set))
    assert report.stands
    assert report.count == 5
    assert report.standing_rate is None
    for motion in report.objects:
        assert motion.failure is None
        assert motion.displacement_mm < 2.0
        assert motion.rotation_deg < 2.0
        assert motion.release_shift_mm == 0.0
    assert report.height_m == pytest.approx(0.25, abs=2e-3)


def test_a_box_hanging_off_the_edge_fails(box_set, box_stack_plan):
    # the top box's centre of mass 2 cm beyond the edge of the one below
    plan = box_stack_plan([0.0, 0.0, 0.07])
    report = verify_plan(plan, objects_of(plan, box_set))
    assert not report.stands
    base, middle, top = report.objects
    assert base.stands and middle.stands
    assert top.failure == "fell"
    assert top.drop_mm > 20.0
    assert top.rotation_deg > 45.0
    assert [m.object_id for m in report.failures] == [top.object_id]


def test_an_object_beside_the_tower_on_the_ground_is_off_tower(box_set, make_plan):
    # what a planner whose tower fell while it planned can write: the second "layer" on the
    # ground next to the first, where it rests undisturbed at its target
    ids = [obj.id for obj in box_set][:2]
    steps = [
        (ids[0], Pose([0.0, 0.0, 0.025], [0.0, 0.0, 0.0, 1.0])),
        (ids[1], Pose([0.3, 0.0, 0.025], [0.0, 0.0, 0.0, 1.0])),
    ]
    plan = make_plan(box_set, steps)
    report = verify_plan(plan, objects_of(plan, box_set))
    assert not report.stands
    base, beside = report.objects
    assert base.failure is None
    assert beside.failure == "off tower"
    assert beside.displacement_mm < 1.0


def placed(obj, world_from_mesh: Rotation, xy, *, bottom_z: float = 0.0) -> Pose:
    """The pose that turns ``obj``'s input mesh by ``world_from_mesh``, puts its centre of mass
    over ``xy`` and its lowest point at ``bottom_z`` (object frames are principal frames, so
    the input mesh's axes are ``scan_from_object``'s)."""
    scan_from_object = np.asarray(obj.metadata["scan_from_object"], dtype=float)
    rotation = world_from_mesh * Rotation.from_matrix(scan_from_object[:3, :3])
    lowest = (obj.load_mesh().vertices @ rotation.as_matrix().T)[:, 2].min()
    return Pose.from_rotation([xy[0], xy[1], bottom_z - lowest], rotation)


def test_a_stick_tilted_past_its_base_tips_over(make_set, make_plan):
    objects = make_set({"stick": trimesh.creation.box([0.02, 0.02, 0.2])})
    # tilted 10 degrees, a 2 x 2 x 20 cm stick has its centre of mass beyond its base corner
    pose = placed(objects.get("stick"), Rotation.from_euler("y", 10, degrees=True), [0, 0])
    report = verify_plan(make_plan(objects, [("stick", pose)]), list(objects))
    assert not report.stands
    assert report.objects[0].rotation_deg > 60.0


def slope_and_cube(make_set, make_plan):
    """A 45 degree slope and a 4 cm cube released on it (friction 0.4 cannot hold it)."""
    size = 0.1
    prism = trimesh.convex.convex_hull(
        [[0, 0, 0], [size, 0, 0], [0, 0, size], [0, size, 0], [size, size, 0], [0, size, size]]
    )  # slope x + z = size
    objects = make_set({"slope": prism, "cube": trimesh.creation.box([0.04, 0.04, 0.04])})
    slope = Pose.from_matrix(np.asarray(objects.get("slope").metadata["scan_from_object"]))
    normal = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    centre = np.array([size / 2, size / 2, size / 2]) + 0.0201 * normal
    cube = placed(
        objects.get("cube"),
        Rotation.from_euler("y", 45, degrees=True),
        centre[:2],
        bottom_z=centre[2] - 0.02 * np.sqrt(2),
    )
    return make_plan(objects, [("slope", slope), ("cube", cube)]), list(objects)


def test_a_box_on_a_steep_slope_slides_off(make_set, make_plan):
    report = verify_plan(*slope_and_cube(make_set, make_plan))
    base, top = report.objects
    assert base.stands
    assert not top.stands
    assert top.slide_mm > 20.0


def fastest_point_speed_mm_s(world, body) -> float:
    """The instantaneous speed bound the judge once said "moving" by: centre-of-mass speed plus
    angular speed times the half diagonal."""
    linear, angular = world.velocity(body)
    half_diagonal = 0.5 * np.linalg.norm(body.obj.extents_m)
    return float((np.linalg.norm(linear) + np.linalg.norm(angular) * half_diagonal) * 1000.0)


def test_a_stone_rocking_in_place_stands(rock_set):
    # a 9.5 x 4.3 x 2.9 cm rock on its most probable resting pose, released with a placement
    # error the 2 mm / 2 degree noise draws: it settles and then rocks on its contact points
    rock = rock_set.get("obj_002")
    rest = resting_poses(rock.load_mesh())[0]
    pose = Pose.from_rotation([0.0, 0.0, rest.com_height_m], rest.rotation)
    error = ([0.0053, 0.0002, 0.0], Rotation.from_rotvec(np.radians([0.1, -3.4, 3.8])))
    params = BuildParams()
    with TowerBuild(params, SimParams(), nominal=False) as build:
        build.place(Placement(rock.id, pose, 0.0, 0.0, 0.0), rock, (np.array(error[0]), error[1]))
        build.hold()
        motion = build.result().motions[0]
        world, body = build.world, build.bodies[0]
        at_end = fastest_point_speed_mm_s(world, body)
        before = world.pose(body)
        steps = round(SPEED_WINDOW_S / SimParams().time_step_s)
        rocking = []
        for _ in range(steps):
            world.step(1)
            rocking.append(fastest_point_speed_mm_s(world, body))
        moved_mm = np.linalg.norm(world.pose(body).position - before.position) * 1000.0
    # by its speed at the last instant it is "moving", and it keeps rocking that fast...
    assert at_end > params.speed_mm_s
    assert np.mean(np.array(rocking) > params.speed_mm_s) > 0.5
    # ...but it goes nowhere: the judge sees it rest
    assert moved_mm < 0.5
    assert motion.failure is None
    assert motion.final_speed_mm_s < 0.2 * params.speed_mm_s
    assert motion.displacement_mm < 3.0


def ramp_and_ball(make_set, make_plan):
    """A 30 cm ramp falling 3 cm along x and a 2 cm ball released on its upper end."""
    length, height, radius = 0.3, 0.03, 0.02
    ramp = trimesh.convex.convex_hull(
        [[0, 0, 0], [length, 0, 0], [0, 0, height], [0, 0.1, 0], [length, 0.1, 0], [0, 0.1, height]]
    )
    ball = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    objects = make_set({"ramp": ramp, "ball": ball})
    ramp_pose = Pose.from_matrix(np.asarray(objects.get("ramp").metadata["scan_from_object"]))
    normal = np.array([height / length, 0.0, 1.0]) / np.hypot(height / length, 1.0)
    on_slope = np.array([0.05, 0.05, height * (1 - 0.05 / length)])
    ball_pose = Pose(on_slope + (radius + 0.0005) * normal, [0.0, 0.0, 0.0, 1.0])
    return make_plan(objects, [("ramp", ramp_pose), ("ball", ball_pose)]), list(objects)


def test_a_ball_that_keeps_rolling_is_moving(make_set, make_plan):
    plan, objects = ramp_and_ball(make_set, make_plan)
    report = verify_plan(plan, objects)
    ramp, ball = report.objects
    assert ramp.stands
    assert ball.failure == "fell"  # it rolled down the ramp and on, over the ground
    # with limits on how far it went out of the way, only its motion at the end is left
    free = BuildParams(displacement_mm=1e4, rotation_deg=180.0)
    ramp, ball = verify_plan(plan, objects, free).objects
    assert ramp.stands
    assert ball.failure == "moving"
    assert ball.final_speed_mm_s > 10 * free.speed_mm_s


def test_a_box_that_slid_and_stopped_is_not_moving_with_or_without_a_rest_exit(make_set, make_plan):
    plan, objects = slope_and_cube(make_set, make_plan)
    # the cube slides off during the hold and lands on the ground: where it ends is not judged
    params = BuildParams(settle_s=0.1, displacement_mm=1e4, rotation_deg=180.0)
    for rest_speed_mm_s in (0.0, 1.0):  # a hold cut short once it rests measures that calm
        with TowerBuild(params, SimParams(), rest_speed_mm_s=rest_speed_mm_s) as build:
            for placement, obj in zip(plan.placements, objects, strict=True):
                build.place(placement, obj)
            build.hold()
            slope, cube = build.result().motions
        assert slope.stands
        assert cube.failure == "off tower"  # not "moving": it has stopped
        assert cube.displacement_mm > 50.0
        assert cube.final_speed_mm_s < 1.0


@pytest.mark.parametrize(("sunk_mm", "failure"), [(5.0, None), (15.0, "inside")])
def test_a_pose_inside_the_tower_is_pushed_clear_like_a_robot_would(
    box_set, box_stack_plan, sunk_mm, failure
):
    plan = box_stack_plan([0.0, 0.0])
    sunk = dataclasses.replace(
        plan.placements[1], pose=plan.placements[1].pose.translated([0.0, 0.0, -sunk_mm / 1000])
    )
    plan = dataclasses.replace(plan, placements=(plan.placements[0], sunk))
    report = verify_plan(plan, objects_of(plan, box_set))
    assert report.objects[1].release_shift_mm == pytest.approx(sunk_mm, abs=1.0)
    assert report.objects[1].failure == failure  # deeper than 10 mm: no robot could do that
    assert report.objects[0].stands


def test_noise_keeps_a_centred_stack_standing(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0, 0.0])
    report = verify_plan(plan, objects_of(plan, box_set), NOISE, rng=3)
    assert report.stands
    assert report.standing_rate == 1.0
    assert len(report.trials) == NOISE.trials
    assert report.seed == 3
    # the placement errors really happened: objects moved while settling from them
    assert max(t.max_displacement_mm for t in report.trials) > 0.5


def test_noise_topples_a_marginal_overhang_sometimes(box_set, box_stack_plan):
    # centre of mass 3 mm inside the edge: stands as planned, not with 3 mm placement errors
    plan = box_stack_plan([0.0, 0.047])
    params = BuildParams(noise_mm=3.0, noise_deg=1.0, trials=8)
    report = verify_plan(plan, objects_of(plan, box_set), params, rng=0)
    assert report.stands
    assert report.standing_rate < 1.0
    fallen = [t for t in report.trials if not t.stands]
    assert all(t.failed_object == plan.placements[1].object_id for t in fallen)


def test_same_seed_same_report_and_errors_follow_the_generator(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.04])
    objects = objects_of(plan, box_set)
    params = BuildParams(noise_mm=3.0, noise_deg=2.0, trials=3)
    first = verify_plan(plan, objects, params, rng=5).to_dict()
    second = verify_plan(plan, objects, params, rng=5).to_dict()
    first.pop("seconds"), second.pop("seconds")
    assert first == second
    a = placement_errors(4, params, np.random.default_rng(1))
    b = placement_errors(4, params, np.random.default_rng(2))
    assert not np.allclose(a[0][0], b[0][0])
    assert all(offset[2] == 0.0 for offset, _ in a)


def test_report_is_one_json_object_with_stands_and_standing_rate(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0])
    params = BuildParams(noise_mm=1.0, trials=2)
    data = json.loads(
        json.dumps(verify_plan(plan, objects_of(plan, box_set), params, rng=0).to_dict())
    )
    assert data["format"] == "stackplan.verify"
    assert data["stands"] is True
    assert 0.0 <= data["standing_rate"] <= 1.0
    assert data["seed"] == 0
    assert data["parameters"]["noise_mm"] == 1.0
    assert data["simulation"]["time_step_s"] == pytest.approx(1 / 240)
    assert [o["object_id"] for o in data["objects"]] == list(plan.object_ids)


def test_an_empty_plan_trivially_stands(box_set, make_plan):
    report = verify_plan(make_plan(box_set, []), [])
    assert report.stands and report.count == 0 and report.height_m == 0.0


def test_bad_calls_raise_parameter_errors(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0])
    objects = objects_of(plan, box_set)
    with pytest.raises(ParameterError, match="needs a random generator or seed"):
        verify_plan(plan, objects, NOISE)
    with pytest.raises(ParameterError, match="2 steps but 1 object given"):
        verify_plan(plan, objects[:1])
    with pytest.raises(ParameterError, match="was given definition"):
        verify_plan(plan, objects[::-1])
    with pytest.raises(ParameterError, match="displacement_mm must be a positive number"):
        BuildParams(displacement_mm=0.0)
    with pytest.raises(ParameterError, match="trials must be an integer >= 1"):
        BuildParams(trials=0)
    with pytest.raises(ParameterError, match="definition must be"):
        BuildParams(definition="mesh")


def test_simulation_parameters_come_from_the_plan(box_stack_plan):
    plan = box_stack_plan([0.0])
    custom = dataclasses.replace(plan, simulation={"time_step_s": 0.002, "future_key": 1})
    assert simulation_from_plan(custom).time_step_s == 0.002
    broken = dataclasses.replace(plan, simulation={"time_step_s": -1.0})
    with pytest.raises(PlanFileError, match="bad simulation parameters"):
        simulation_from_plan(broken)


def test_verify_reads_the_plans_simulation_once(box_set, box_stack_plan, caplog):
    plan = box_stack_plan([0.0])
    custom = dataclasses.replace(plan, simulation={"future_key": 1})
    with caplog.at_level("WARNING", logger="stackplan"):
        verify_plan(custom, objects_of(custom, box_set), source="p.json")
    warnings = [r.getMessage() for r in caplog.records if "future_key" in r.getMessage()]
    assert warnings == ["p.json: ignoring unknown simulation keys future_key"]
    broken = dataclasses.replace(plan, simulation={"time_step_s": -1.0})
    with pytest.raises(PlanFileError, match=r"^p\.json: bad simulation parameters"):
        verify_plan(broken, objects_of(broken, box_set), source="p.json")
