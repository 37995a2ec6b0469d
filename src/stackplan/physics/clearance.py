"""Penetration between a body and everything else in a world, and releasing it clear.

A robot lowers an object until it touches; it can never put it *inside* the tower. When a pose
with a placement error would put an object into the tower (or the ground), :func:`lift_clear`
raises it straight up until it no longer penetrates, as the robot's last centimetres would.
"""

from __future__ import annotations

from stackplan.physics.world import Body, World


def penetration_m(world: World, body: Body, *, probe_m: float = 0.01) -> float:
    """Deepest penetration of ``body`` into any other body or the ground, metres (0 if none).

    Uses the engine's signed closest distances (negative inside), so it needs no step.
    """
    client = world.client
    others = [world.ground_uid, *(b.uid for b in world.bodies if b.uid != body.uid)]
    deepest = 0.0
    for uid in others:
        for point in client.getClosestPoints(body.uid, uid, probe_m):
            deepest = min(deepest, float(point[8]))
    return -deepest


def lift_clear(
    world: World,
    body: Body,
    *,
    tolerance_m: float,
    max_lift_m: float = 0.1,
    max_rounds: int = 50,
) -> float:
    """Raise ``body`` along +z until it penetrates nothing by more than ``tolerance_m``.

    Returns the lift in metres (0 when the pose was already clear). Each round raises the body
    by the current penetration depth plus half the tolerance; the depth is measured along the
    contact normal, so a few rounds are needed on slanted contacts. Stops at ``max_lift_m``.
    """
    lifted = 0.0
    for _ in range(max_rounds):
        depth = penetration_m(world, body)
        if depth <= tolerance_m or lifted >= max_lift_m:
            break
        step = min(depth + 0.5 * tolerance_m, max_lift_m - lifted)
        world.set_pose(body, world.pose(body).translated([0.0, 0.0, step]))
        lifted += step
    return lifted
