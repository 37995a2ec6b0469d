"""A pick-and-place sequence for a robot: where each object goes, in the robot's base frame.

Per object, in plan order: a ``pre_place`` pose ``clearance_m`` straight above the target (the
world's +z), the ``place`` pose (the target) and a ``release``. Every pose is the pose of the
*object frame* (origin at the object's centre of mass, axes along its principal axes of
inertia: the frame of the plan's poses), expressed in the robot's *base frame*: a robot moves
its gripper so that the grasped object's frame reaches it (the grasp offset is the robot's).
Where the objects are picked from is not part of a plan, so the sequence has no pick poses.

Conventions, written into the file as well: metres; quaternions unit, Hamilton, scalar last
(x, y, z, w), each the rotation from the base frame to the object frame
(``p_base = R(q) p_object + t``); the base frame is given as its pose in the world
(``world_from_base``), so ``base_from_object = inverse(world_from_base) * world_from_object``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.physics.pose import Pose
from stackplan.planfile import Plan

PICKPLACE_FORMAT = "stackplan.pickplace"
PICKPLACE_VERSION = 1

CONVENTIONS = {
    "units": "metres, kilograms",
    "quaternion": "unit, Hamilton, scalar last: [x, y, z, w]",
    "pose": (
        "position and quaternion_xyzw of the object frame (origin at the object's centre of "
        "mass, axes along its principal axes of inertia; the plan's pose frame) in the robot "
        "base frame: p_base = R(q) p_object + position"
    ),
    "base_frame": (
        "base_in_world is the pose of the robot base in the world (world_from_base); every "
        "other pose is base_from_object = inverse(world_from_base) * world_from_object"
    ),
    "pre_place": "clearance_m straight above the place pose along the world's +z",
}


def parse_base_frame(text: str) -> Pose:
    """``"x,y,z"`` or ``"x,y,z,qx,qy,qz,qw"`` (metres; quaternion scalar last) as a Pose."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise ParameterError(
            f"--base-frame {text!r}: expected x,y,z or x,y,z,qx,qy,qz,qw numbers"
        ) from None
    if len(values) == 3:
        values += [0.0, 0.0, 0.0, 1.0]
    if len(values) != 7 or not np.all(np.isfinite(values)):
        raise ParameterError(
            f"--base-frame {text!r}: expected 3 or 7 finite numbers, got {len(values)}"
        )
    if np.linalg.norm(values[3:]) < 1e-9:
        raise ParameterError(f"--base-frame {text!r}: the quaternion must not be zero")
    return Pose(values[:3], values[3:])


def in_base(world_from_base: Pose, world_from_object: Pose) -> Pose:
    """``base_from_object``: a world pose expressed in the base frame."""
    inverse = world_from_base.rotation.inv()
    return Pose.from_rotation(
        inverse.apply(world_from_object.position - world_from_base.position),
        inverse * world_from_object.rotation,
    )


def _pose_dict(pose: Pose) -> dict[str, list[float]]:
    return {
        "position": [float(v) for v in pose.position],
        "quaternion_xyzw": [float(v) for v in pose.quaternion_xyzw],
    }


def pickplace_sequence(
    plan: Plan,
    objects: Sequence[ObjectDef],
    *,
    base_in_world: Pose | None = None,
    clearance_m: float = 0.05,
) -> dict[str, Any]:
    """The pick-and-place file's content (JSON-serialisable) for ``plan``.

    Parameters
    ----------
    plan : Plan
    objects : sequence of ObjectDef
        Each placement's definition, in plan order (for its mass and size).
    base_in_world : Pose, optional
        The robot base's pose in the world (identity: the base frame is the world frame).
    clearance_m : float
        Height of the pre-place pose above the place pose.
    """
    base = base_in_world or Pose.identity()
    if not (np.isfinite(clearance_m) and clearance_m >= 0):
        raise ParameterError(f"clearance must be a number >= 0, got {clearance_m!r}")
    if len(objects) != plan.count:
        raise ParameterError(f"the plan has {plan.count} steps but {len(objects)} objects given")
    steps = []
    for index, (placement, obj) in enumerate(zip(plan.placements, objects, strict=True)):
        target = placement.pose
        above = target.translated([0.0, 0.0, clearance_m])
        steps.append(
            {
                "index": index,
                "object": obj.id,
                "mass_kg": obj.mass_kg,
                "extents_m": [float(v) for v in obj.extents_m],
                "actions": [
                    {"action": "move", "name": "pre_place", **_pose_dict(in_base(base, above))},
                    {"action": "move", "name": "place", **_pose_dict(in_base(base, target))},
                    {"action": "release"},
                ],
                "target_in_world": _pose_dict(target),
            }
        )
    return {
        "format": PICKPLACE_FORMAT,
        "version": PICKPLACE_VERSION,
        "conventions": CONVENTIONS,
        "base_in_world": _pose_dict(base),
        "clearance_m": float(clearance_m),
        "plan": {
            "planner": plan.planner,
            "seed": plan.seed,
            "count": plan.count,
            "objects_root": plan.objects_root,
        },
        "steps": steps,
    }
