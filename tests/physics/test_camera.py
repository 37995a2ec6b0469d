import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.physics import Pose, World
from stackplan.physics.camera import Camera, Lighting, add_floor, capture, set_color
from stackplan.physics.clearance import penetration_m, push_clear


@pytest.fixture
def cube_world(make_set):
    objects = make_set({"cube": trimesh.creation.box([0.1, 0.1, 0.1])})
    with World() as world:
        body = world.add(objects.get("cube"), pose=Pose([0, 0, 0.05], [0, 0, 0, 1]))
        yield world, body


def test_a_camera_above_sees_the_cube_in_the_middle_at_its_distance(cube_world):
    world, body = cube_world
    camera = Camera(
        eye=[0, 0, 1.0], target=[0, 0, 0], up=[0, 1, 0], fov_deg=30, width=64, height=48
    )
    frame = capture(world, camera, lighting=Lighting(shadow=False))
    assert frame.rgb.shape == (48, 64, 3) and frame.rgb.dtype == np.uint8
    assert frame.segmentation[24, 32] == body.uid
    assert frame.segmentation[0, 0] != body.uid
    assert frame.depth_m[24, 32] == pytest.approx(0.9, abs=0.01)  # the cube's top face
    # the cube spans 0.1 m at 0.9 m: 2 * atan(0.05 / 0.9) of the 30 degree field, 48 rows
    rows = np.flatnonzero(frame.mask([body]).any(axis=1))
    expected = 48 * np.degrees(2 * np.arctan(0.05 / 0.9)) / 30
    assert len(rows) == pytest.approx(expected, abs=2)


def test_framing_keeps_the_whole_box_inside_every_view(cube_world):
    world, body = cube_world
    bounds = world.aabb(body)
    for yaw in (0.0, 45.0, 200.0):
        camera = Camera.framing(bounds, yaw_deg=yaw, pitch_deg=-25.0, width=80, height=120)
        mask = capture(world, camera).mask([body])
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        assert rows.size and cols.size
        assert rows.min() > 0 and rows.max() < 119 and cols.min() > 0 and cols.max() < 79
        # and it is framed closely: the cube fills a good part of the height or the width
        assert max(np.ptp(rows) / 120, np.ptp(cols) / 80) > 0.4


def test_orbit_yaw_and_pitch_conventions():
    camera = Camera.orbit([0, 0, 0], distance=2.0, yaw_deg=0.0, pitch_deg=0.0)
    assert np.allclose(camera.eye, [0, -2, 0])  # yaw 0 looks along +y
    camera = Camera.orbit([0, 0, 0], distance=2.0, yaw_deg=90.0, pitch_deg=-90.0)
    assert np.allclose(camera.eye, [0, 0, 2], atol=1e-12)  # pitch -90 looks straight down


def test_colour_and_floor_change_the_picture_not_the_physics(cube_world):
    world, body = cube_world
    camera = Camera(eye=[0.4, -0.4, 0.3], target=[0, 0, 0.05], width=48, height=48)
    set_color(world, body, (1.0, 0.0, 0.0, 1.0))
    red = capture(world, camera).rgb[capture(world, camera).mask([body])]
    assert red[:, 0].mean() > 2 * red[:, 1].mean()
    floor = add_floor(world, half_size_m=0.5, square_m=0.1)
    assert floor not in [b.uid for b in world.bodies]
    world.step(120)
    assert world.pose(body).position[2] == pytest.approx(0.05, abs=1e-3)  # rests on the ground
    with pytest.raises(ParameterError, match="rgba"):
        set_color(world, body, (2.0, 0, 0, 1))


def test_bad_cameras_are_rejected():
    with pytest.raises(ParameterError, match="eye and target must differ"):
        Camera(eye=[0, 0, 0], target=[0, 0, 0])
    with pytest.raises(ParameterError, match="fov_deg"):
        Camera(eye=[0, 0, 1], target=[0, 0, 0], fov_deg=0.0)
    with pytest.raises(ParameterError, match="bounds must be"):
        Camera.framing(np.zeros(3), yaw_deg=0, pitch_deg=0)


def test_push_clear_moves_a_sunk_body_up_until_it_touches(cube_world):
    world, body = cube_world
    world.set_pose(body, Pose([0, 0, 0.04], [0, 0, 0, 1]))
    assert penetration_m(world, body) == pytest.approx(0.01, abs=1e-4)
    moved = push_clear(world, body, tolerance_m=1e-4)
    assert moved == pytest.approx([0.0, 0.0, 0.01], abs=2e-4)
    assert penetration_m(world, body) <= 1e-4
    assert np.all(push_clear(world, body, tolerance_m=1e-4) == 0.0)


def test_push_clear_moves_a_body_pressed_into_a_neighbour_sideways(make_set):
    objects = make_set({f"cube{i}": trimesh.creation.box([0.1, 0.1, 0.1]) for i in range(2)})
    with World() as world:
        world.add(objects.get("cube0"), pose=Pose([0, 0, 0.05], [0, 0, 0, 1]))
        pressed = world.add(objects.get("cube1"), pose=Pose([0.097, 0, 0.05], [0, 0, 0, 1]))
        moved = push_clear(world, pressed, tolerance_m=1e-4)
        assert penetration_m(world, pressed) <= 1e-4
        # out sideways, not 10 cm up over the neighbour; the engine's penetration directions
        # are approximate (a few sampled axes), so the move is near the least, not exactly it
        assert moved[0] == pytest.approx(0.003, abs=5e-4)
        assert np.linalg.norm(moved) < 0.004
