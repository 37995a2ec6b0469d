import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.export import ROOT_NODE, Y_UP_FROM_Z_UP, export_tower, tower_scene
from stackplan.physics import Pose


@pytest.fixture
def turned_plan(box_set, make_plan):
    steps = [
        (obj.id, Pose.from_euler_xyz([0.01 * i, -0.005 * i, 0.025 + 0.05 * i], [0, 0, 0.4 * i]))
        for i, obj in enumerate(box_set.objects[:3])
    ]
    return make_plan(box_set, steps, seed=11)


def test_the_glb_loads_back_with_one_geometry_per_object_at_its_pose(
    tmp_path, box_set, turned_plan
):
    objects = [box_set.get(i) for i in turned_plan.object_ids]
    path = export_tower(turned_plan, objects, tmp_path / "tower.glb")
    scene = trimesh.load(path)
    assert isinstance(scene, trimesh.Scene)
    assert sorted(scene.geometry) == sorted(turned_plan.object_ids)
    assert sorted(scene.graph.nodes_geometry) == sorted(turned_plan.object_ids)
    for placement, obj in zip(turned_plan.placements, objects, strict=True):
        transform, geometry = scene.graph[placement.object_id]
        assert geometry == obj.id
        assert np.allclose(transform, Y_UP_FROM_Z_UP @ placement.pose.matrix(), atol=1e-6)
        mesh = scene.geometry[geometry]
        assert np.allclose(
            np.sort(mesh.vertices, axis=0), np.sort(obj.load_mesh().vertices, axis=0), atol=1e-6
        )
    # y is up: the three 5 cm boxes make a 15 cm tower along y, resting on y = 0
    assert scene.bounds[0, 1] == pytest.approx(0.0, abs=1e-6)
    assert scene.bounds[1, 1] == pytest.approx(0.15, abs=1e-6)
    assert scene.metadata["seed"] == 11
    assert scene.metadata["up_axis"] == "y"
    assert [s["object"] for s in scene.metadata["steps"]] == list(turned_plan.object_ids)


def test_z_up_keeps_the_world_frame(box_set, turned_plan):
    objects = [box_set.get(i) for i in turned_plan.object_ids]
    scene = tower_scene(turned_plan, objects, up="z")
    for placement in turned_plan.placements:
        transform, _ = scene.graph[placement.object_id]
        assert np.allclose(transform, placement.pose.matrix())
    assert scene.graph.base_frame == ROOT_NODE


def test_bad_export_arguments(box_set, turned_plan):
    objects = [box_set.get(i) for i in turned_plan.object_ids]
    with pytest.raises(ParameterError, match="up must be"):
        tower_scene(turned_plan, objects, up="x")
    with pytest.raises(ParameterError, match="3 steps but 2 objects given"):
        tower_scene(turned_plan, objects[:2])
