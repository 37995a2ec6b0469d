"""The MJCF scene loads in MuJoCo with the masses, inertias, poses and friction planned."""

import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.export.bundle import write_format
from stackplan.export.mjcf import MujocoParams, mjcf_text
from stackplan.physics import Pose, SimParams

mujoco = pytest.importorskip("mujoco")


@pytest.fixture
def turned_plan(box_set, make_plan):
    steps = [
        (obj.id, Pose.from_euler_xyz([0.01 * i, -0.005 * i, 0.025 + 0.05 * i], [0, 0, 0.4 * i]))
        for i, obj in enumerate(box_set.objects[:3])
    ]
    return make_plan(box_set, steps)


def test_the_exported_scene_loads_with_the_objects_masses_inertias_and_poses(
    tmp_path, box_set, turned_plan
):
    objects = [box_set.get(i) for i in turned_plan.object_ids]
    path = write_format(
        "mjcf", tmp_path / "scene.xml", turned_plan, objects, simulation=SimParams()
    )[0]
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for placement, obj in zip(turned_plan.placements, objects, strict=True):
        body = model.body(obj.id)
        assert body.mass[0] == pytest.approx(obj.mass_kg, rel=1e-9)
        assert np.allclose(body.inertia, obj.inertia_diagonal_kg_m2, rtol=1e-9)
        assert np.allclose(data.body(obj.id).xpos, placement.pose.position, atol=1e-9)
        x, y, z, w = placement.pose.quaternion_xyzw
        assert np.allclose(np.abs(np.dot(data.body(obj.id).xquat, [w, x, y, z])), 1.0)
        assert model.body_jntnum[body.id] == 1
        assert model.jnt_type[model.body_jntadr[body.id]] == mujoco.mjtJoint.mjJNT_FREE
    # the meshes were copied beside the scene and referenced relatively
    assert (tmp_path / "meshes" / objects[0].id / "full.obj").is_file()
    assert model.ngeom == 1 + len(objects)  # the ground and one convex part per box


def test_friction_is_the_product_pybullet_uses(box_set, make_set):
    simulation = SimParams(ground_friction=0.5)
    boxes = list(box_set.objects[:2])  # friction 0.8 each
    poses = [Pose([0, 0, 0.025 + 0.05 * i], [0, 0, 0, 1]) for i in range(2)]
    model = mujoco.MjModel.from_xml_string(mjcf_text(boxes, poses, simulation=simulation))
    assert model.geom(boxes[0].id + "/part_000").friction[0] == pytest.approx(0.64)
    assert model.npair == 2  # the ground with each box
    assert np.allclose(model.pair_friction[:, 0], 0.4)
    # objects of different friction: every pair of geoms of two objects is listed
    slippery = make_set({"ice": trimesh.creation.box([0.1, 0.1, 0.05])}, friction=0.25).get("ice")
    mixed = [boxes[0], slippery]
    model = mujoco.MjModel.from_xml_string(mjcf_text(mixed, poses, simulation=simulation))
    assert model.npair == 3
    assert sorted(np.round(model.pair_friction[:, 0], 6)) == [0.125, 0.2, 0.4]
    assert not model.geom_contype.any()


def test_a_multi_part_object_keeps_pybullets_rest_gap(rock_set):
    rock = next(o for o in rock_set if len(o.metadata["files"]["fine_parts"]) > 1)
    xml = mjcf_text([rock], [Pose.identity()], simulation=SimParams())
    model = mujoco.MjModel.from_xml_string(xml)
    assert np.allclose(model.geom_margin[1:], 0.001)
    assert np.allclose(model.pair_margin, 0.001)
    flush = mjcf_text(
        [rock], [Pose.identity()], simulation=SimParams(), params=MujocoParams(compound_gap_m=0)
    )
    assert np.allclose(mujoco.MjModel.from_xml_string(flush).pair_margin, 0.0)


def test_bad_scene_arguments(box_set):
    with pytest.raises(ParameterError, match="2 objects but 1 poses"):
        mjcf_text(box_set.objects[:2], [Pose.identity()], simulation=SimParams())
    with pytest.raises(ParameterError, match="each object once"):
        mjcf_text([box_set.objects[0]] * 2, [Pose.identity()] * 2, simulation=SimParams())
    with pytest.raises(ParameterError, match="condim must be 3, 4 or 6"):
        MujocoParams(condim=5)
