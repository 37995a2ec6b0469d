"""Pick-and-place poses in the robot base frame map back to the world targets."""

import json

import numpy as np
import pytest

from stackplan.errors import ParameterError
from stackplan.export.bundle import write_format
from stackplan.export.pickplace import parse_base_frame, pickplace_sequence
from stackplan.physics import Pose, SimParams


def world_pose(base: Pose, pose: dict) -> Pose:
    """``world_from_base * base_from_object``."""
    local = Pose(pose["position"], pose["quaternion_xyzw"])
    return Pose.from_rotation(
        base.position + base.rotation.apply(local.position), base.rotation * local.rotation
    )


def test_poses_in_a_turned_and_shifted_base_frame_map_back_to_the_targets(
    tmp_path, box_set, make_plan
):
    steps = [
        (obj.id, Pose.from_euler_xyz([0.01 * i, 0.02, 0.025 + 0.05 * i], [0.1, 0.0, 0.7 * i]))
        for i, obj in enumerate(box_set.objects[:3])
    ]
    plan = make_plan(box_set, steps)
    base = parse_base_frame("0.4,-0.3,0.1,0.1,0.2,0.3,0.9")
    objects = [box_set.get(i) for i in plan.object_ids]
    path = write_format(
        "pickplace",
        tmp_path / "pp.json",
        plan,
        objects,
        simulation=SimParams(),
        base_in_world=base,
        clearance_m=0.08,
    )[0]
    data = json.loads(path.read_text())
    assert "x, y, z, w" in data["conventions"]["quaternion"]
    assert np.allclose(data["base_in_world"]["quaternion_xyzw"], base.quaternion_xyzw)
    for step, (object_id, target) in zip(data["steps"], steps, strict=True):
        assert step["object"] == object_id
        pre, place, release = step["actions"]
        assert [pre["name"], place["name"], release["action"]] == ["pre_place", "place", "release"]
        back = world_pose(base, place)
        assert np.allclose(back.position, target.position, atol=1e-12)
        assert abs(np.dot(back.quaternion_xyzw, target.quaternion_xyzw)) == pytest.approx(1.0)
        above = world_pose(base, pre)
        assert np.allclose(above.position - target.position, [0, 0, 0.08], atol=1e-12)
        # the base frame is really not the world's: the numbers differ from the targets
        assert not np.allclose(place["position"], target.position, atol=1e-3)


def test_the_identity_base_frame_gives_the_targets(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.01])
    data = pickplace_sequence(plan, [box_set.get(i) for i in plan.object_ids])
    for step, placement in zip(data["steps"], plan.placements, strict=True):
        assert np.allclose(step["actions"][1]["position"], placement.pose.position)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2", "3 or 7 finite numbers, got 2"),
        ("a,b,c", "expected x,y,z"),
        ("0,0,0,0,0,0,0", "zero"),
    ],
)
def test_a_bad_base_frame_is_a_one_line_error(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_base_frame(text)
