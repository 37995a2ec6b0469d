"""MuJoCo as a second judge: the same build and failure rules as pybullet's."""

import pytest

from stackplan.physics.build import BuildParams
from stackplan.verify import verify_plan

pytest.importorskip("mujoco")


def objects_of(plan, object_set):
    return [object_set.get(i) for i in plan.object_ids]


def test_a_box_stack_stands_in_mujoco(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0, 0.0])
    report = verify_plan(plan, objects_of(plan, box_set), engine="mujoco")
    assert report.engine == "mujoco"
    assert report.stands
    for motion in report.objects:
        assert motion.displacement_mm < 1.0
        assert motion.rotation_deg < 1.0
        assert motion.release_shift_mm == 0.0
    assert report.height_m == pytest.approx(0.15, abs=2e-3)
    data = report.to_dict()
    assert data["engine"] == "mujoco"
    assert data["engine_parameters"]["cone"] == "elliptic"


def test_a_box_hanging_off_the_edge_falls_in_mujoco(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0, 0.07])
    report = verify_plan(plan, objects_of(plan, box_set), engine="mujoco")
    assert not report.stands
    base, middle, top = report.objects
    assert base.stands and middle.stands
    assert top.failure == "fell"
    assert top.rotation_deg > 45.0


def test_noise_in_mujoco_keeps_a_centred_stack_and_topples_a_marginal_one(box_set, box_stack_plan):
    params = BuildParams(noise_mm=3.0, noise_deg=1.0, trials=6)
    centred = box_stack_plan([0.0, 0.0])
    report = verify_plan(centred, objects_of(centred, box_set), params, rng=0, engine="mujoco")
    assert report.standing_rate == 1.0
    marginal = box_stack_plan([0.0, 0.047])
    report = verify_plan(marginal, objects_of(marginal, box_set), params, rng=0, engine="mujoco")
    assert report.stands
    assert report.standing_rate < 1.0


def test_a_pose_sunk_into_the_tower_is_pushed_clear_in_mujoco(box_set, box_stack_plan):
    import dataclasses

    plan = box_stack_plan([0.0, 0.0])
    sunk = dataclasses.replace(
        plan.placements[1], pose=plan.placements[1].pose.translated([0.0, 0.0, -0.005])
    )
    plan = dataclasses.replace(plan, placements=(plan.placements[0], sunk))
    report = verify_plan(plan, objects_of(plan, box_set), engine="mujoco")
    assert report.objects[1].release_shift_mm == pytest.approx(5.0, abs=1.0)
    assert report.stands


def test_an_unknown_engine_is_refused(box_set, box_stack_plan):
    from stackplan.errors import ParameterError

    plan = box_stack_plan([0.0])
    with pytest.raises(ParameterError, match="engine must be"):
        verify_plan(plan, objects_of(plan, box_set), engine="ode")


def test_a_two_part_box_rests_a_millimetre_up_in_both_engines(tmp_path, make_plan):
    """pybullet keeps a 1 mm collision margin on each part of a compound shape; the MuJoCo
    scene's rest gap reproduces it, while a one-part box touches in both."""
    import trimesh

    from stackplan.assets import load_object_set
    from stackplan.assets.writer import write_manifest, write_object_folder
    from stackplan.geometry.massprops import principal_frame
    from stackplan.physics import Pose

    box, props = principal_frame(trimesh.creation.box([0.1, 0.1, 0.05]), 2650.0, name="box")
    halves = [
        trimesh.intersections.slice_mesh_plane(box, normal, [0, 0, 0], cap=True)
        for normal in ([1, 0, 0], [-1, 0, 0])
    ]
    for name, parts in (("one", [box]), ("two", halves)):
        write_object_folder(
            tmp_path / name,
            object_id=name,
            mesh=box,
            convex_parts=parts,
            fine_parts=parts,
            props=props,
        )
    write_manifest(tmp_path, ["one", "two"])
    object_set = load_object_set(tmp_path)
    for name, gap_mm in (("one", 0.0), ("two", 1.0)):
        plan = make_plan(object_set, [(name, Pose([0, 0, 0.027], [0, 0, 0, 1]))])
        for engine in ("pybullet", "mujoco"):
            report = verify_plan(plan, [object_set.get(name)], engine=engine)
            rest_mm = 2.0 - report.objects[0].drop_mm  # released 2 mm up
            assert rest_mm == pytest.approx(gap_mm, abs=0.1), (name, engine)
