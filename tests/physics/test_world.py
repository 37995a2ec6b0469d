import numpy as np
import pytest
import trimesh

from stackplan.physics import Pose, World


def test_two_worlds_in_one_process_are_independent(box_set):
    box = box_set.objects[0]
    with World() as first, World() as second:
        a = first.add(box, pose=Pose([0, 0, 0.5], [0, 0, 0, 1]))
        b = second.add(box, pose=Pose([0, 0, 0.5], [0, 0, 0, 1]))
        first.step(120)
        assert first.pose(a).position[2] < 0.45
        assert second.pose(b).position[2] == pytest.approx(0.5)


def test_urdf_reports_mass_and_inertia_from_object_json(box_set):
    box = box_set.objects[0]
    with World() as world:
        body = world.add(box)
        info = world.client.getDynamicsInfo(body.uid, -1)
        assert info[0] == pytest.approx(box.mass_kg)
        assert np.allclose(info[2], box.inertia_diagonal_kg_m2)
        assert info[1] == pytest.approx(box.friction)


def test_snapshot_restores_poses_velocities_and_frozen_flags(box_set):
    with World() as world:
        lower = world.add(box_set.objects[0], pose=Pose([0, 0, 0.0255], [0, 0, 0, 1]))
        upper = world.add(box_set.objects[1], pose=Pose([0.01, 0, 0.2], [0, 0, 0, 1]))
        world.step(10)
        before = [world.pose(b) for b in (lower, upper)]
        velocity = world.velocity(upper)
        for _ in range(5):
            with world.snapshot():
                world.set_static(lower, True)
                world.set_pose(upper, Pose([0.3, 0.1, 0.4], [0.3, 0.1, 0, 1]))
                world.step(50)
        assert not world.is_static(lower)
        for body, pose in zip((lower, upper), before, strict=True):
            assert np.allclose(world.pose(body).position, pose.position, atol=1e-12)
        assert np.allclose(world.velocity(upper)[0], velocity[0], atol=1e-12)
        info = world.client.getDynamicsInfo(lower.uid, -1)
        assert info[0] == pytest.approx(box_set.objects[0].mass_kg)


def test_kinetic_energy_of_a_falling_box(make_set):
    objects = make_set({"cube": trimesh.creation.box([0.1, 0.1, 0.1])})
    with World() as world:
        body = world.add(objects.objects[0], pose=Pose([0, 0, 1.0], [0, 0, 0, 1]))
        world.step(24)  # 0.1 s of free fall
        speed = np.linalg.norm(world.velocity(body)[0])
        assert world.kinetic_energy(body) == pytest.approx(
            0.5 * objects.objects[0].mass_kg * speed**2
        )
        assert speed == pytest.approx(0.981, rel=0.02)


def test_reset_world_evolves_exactly_like_a_new_one(box_set):
    def drop(world):
        body = world.add(box_set.objects[0], pose=Pose.from_euler_xyz([0, 0, 0.2], [0.3, 0.2, 0]))
        world.step(200)
        return world.pose(body)

    with World() as fresh:
        expected = drop(fresh)
    with World() as world:
        world.add(box_set.objects[1], pose=Pose([0.3, 0, 0.1], [0, 0, 0, 1]))
        world.step(50)
        world.reset()
        assert world.bodies == ()
        got = drop(world)
    assert np.array_equal(got.position, expected.position)
    assert np.array_equal(got.quaternion_xyzw, expected.quaternion_xyzw)


def test_aabb_is_the_exact_box_of_the_collision_shape(box_set):
    box = box_set.objects[0]
    pose = Pose.from_euler_xyz([0.1, -0.2, 0.5], [0.3, 0.4, 0.5])
    corners = np.array(np.meshgrid(*box.bounds_m.T)).reshape(3, -1).T
    expected = pose.transform_points(corners)
    with World() as world:
        body = world.add(box, pose=pose)
        assert np.allclose(world.aabb(body), [expected.min(0), expected.max(0)], atol=1e-6)
        elsewhere = Pose([1.0, 0, 0], [0, 0, 0, 1])
        shifted = box.bounds_m + np.array([1.0, 0.0, 0.0])
        assert np.allclose(world.aabb(body, elsewhere), shifted, atol=1e-6)


def test_resting_boxes_touch_without_a_margin_gap(box_set):
    lower_box, upper_box = box_set.objects[:2]
    with World() as world:
        lower = world.add(lower_box, pose=Pose([0, 0, 0.026], [0, 0, 0, 1]))
        upper = world.add(upper_box, pose=Pose([0, 0, 0.08], [0, 0, 0, 1]))
        world.step(480)
        assert world.pose(lower).position[2] == pytest.approx(0.025, abs=1e-4)
        assert world.pose(upper).position[2] == pytest.approx(0.075, abs=2e-4)
