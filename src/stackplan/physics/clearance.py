"""Penetration between a body and everything else in a world, and moving a body clear of it.

A robot can never put an object *inside* the tower: where a pose would (the tower below has
settled a little, or a placement error pushes the object into a neighbour), a compliant
placement ends with the object touching instead. :func:`push_clear` models that by the
smallest move: it pushes the body out along the contact normal of its deepest penetration,
round after round, until nothing is penetrated deeper than a tolerance. A pose sunk into the
object below is pushed up; one pressed against a neighbour's side is pushed sideways. Bullet's
penetration directions between convex hulls are approximate (it tries a set of sampled axes),
so the move is close to the least one, not exactly it: 3 mm into a cube's side comes out as
about (3, 1, 1) mm.
"""

from __future__ import annotations

import numpy as np

from stackplan.physics.world import Body, World


def _deepest(world: World, body: Body, probe_m: float) -> tuple[float, np.ndarray]:
    """Deepest penetration (metres, >= 0) and the unit normal that separates ``body`` from it."""
    client = world.client
    others = [world.ground_uid, *(b.uid for b in world.bodies if b.uid != body.uid)]
    depth, normal = 0.0, np.array([0.0, 0.0, 1.0])
    for uid in others:
        for point in client.getClosestPoints(body.uid, uid, probe_m):
            if -float(point[8]) > depth:
                # contactNormalOnB points from the other body towards this one
                depth, normal = -float(point[8]), np.asarray(point[7], dtype=float)
    return depth, normal


def penetration_m(world: World, body: Body, *, probe_m: float = 0.01) -> float:
    """Deepest penetration of ``body`` into any other body or the ground, metres (0 if none).

    Uses the engine's signed closest distances (negative inside), so it needs no step.
    """
    return _deepest(world, body, probe_m)[0]


def push_clear(
    world: World,
    body: Body,
    *,
    tolerance_m: float,
    max_move_m: float = 0.1,
    max_rounds: int = 50,
) -> np.ndarray:
    """Move ``body`` the least way out of everything it penetrates deeper than ``tolerance_m``.

    Each round moves it along the separating normal of its deepest penetration by that depth
    plus half the tolerance (so it ends just touching). Stops after ``max_rounds`` or once it
    has moved ``max_move_m``.

    Returns
    -------
    (3,) float
        The total move in metres (zeros when the pose was already clear).
    """
    start = world.pose(body).position
    moved = np.zeros(3)
    for _ in range(max_rounds):
        depth, normal = _deepest(world, body, 0.01)
        if depth <= tolerance_m or float(np.linalg.norm(moved)) >= max_move_m:
            break
        world.set_pose(body, world.pose(body).translated((depth + 0.5 * tolerance_m) * normal))
        moved = world.pose(body).position - start
    return moved
