"""The paper's stack inside a physics world, and the object under test beside it.

A planner's world holds only the stack (the objects placed so far, at their planned poses) and
the candidate object being tried; loose objects never enter it. :class:`Stack` is the live
stack: its bodies, its top object, the top of its bounding box and its polygon of support.
:class:`Candidate` holds one object with both of its definitions loaded, the one not in use
parked out of reach, so a candidate can switch to its full definition and back without
loading files and inside one saved state.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.physics.pose import Pose
from stackplan.physics.world import Body, Definition, World
from stackplan.planfile import Placement
from stackplan.planning.support import SupportPolygon

#: Where the unused definition of a candidate waits: high above the ground, far from the stack,
#: frozen. Nothing reaches it, and a frozen body far from everything takes no part in a step.
PARK_POSITIONS_M = {"convex": (50.0, 0.0, 50.0), "full": (50.0, 10.0, 50.0)}

#: What "the polygon of support of the stack" is: the x-y footprint of the top object, or the
#: contact polygon under the top object (see docs/paper-interpretation.md).
SupportMode = Literal["footprint", "contacts"]


@dataclass(frozen=True)
class Level:
    """One object of a stack: where it is and what holds it up.

    Attributes
    ----------
    obj : ObjectDef
    pose : Pose
        Its planned pose (object frame, world frame).
    support : SupportPolygon
        The polygon of support under it, as measured when it was placed (the convex hull of
        its contact points, x-y). The next object is dropped over its centroid.
    """

    obj: ObjectDef
    pose: Pose
    support: SupportPolygon


def ground_support(half_width_m: float) -> SupportPolygon:
    """The support the ground offers the first object: a square centred on the origin."""
    return SupportPolygon.rectangle([-half_width_m, -half_width_m], [half_width_m, half_width_m])


class Stack:
    """The placed objects of a stack, loaded in ``world`` at their planned poses.

    Parameters
    ----------
    world : World
    levels : sequence of Level
        Bottom first.
    ground : SupportPolygon
        The polygon of support of an empty stack (the ground's region where the first object
        goes; see :func:`ground_support`).
    definition : {"convex", "full"}
        Which definition the stack's bodies use (the paper's planner uses ``"convex"``).
    support_mode : {"footprint", "contacts"}
        The polygon of support of a non-empty stack: ``"footprint"``, the x-y convex hull of
        the top object's collision shape at its planned pose (the region the stack offers the
        next object); ``"contacts"``, the polygon of support measured under the top object
        (:attr:`Level.support`).
    frozen : bool
        Load the bodies frozen (mass 0), as the paper's validity test wants them.
    """

    def __init__(
        self,
        world: World,
        levels: Sequence[Level] = (),
        *,
        ground: SupportPolygon,
        definition: Definition = "convex",
        support_mode: SupportMode = "footprint",
        frozen: bool = True,
    ) -> None:
        if support_mode not in ("footprint", "contacts"):
            raise ParameterError(
                f"support_mode must be 'footprint' or 'contacts', got {support_mode!r}"
            )
        self.world = world
        self.ground = ground
        self.definition = definition
        self.support_mode = support_mode
        self._levels: list[Level] = []
        self._bodies: list[Body] = []
        self._footprints: list[SupportPolygon] = []
        self._top_z = 0.0
        for level in levels:
            self.push(level, frozen=frozen)

    # -- contents -------------------------------------------------------------------------
    @property
    def levels(self) -> tuple[Level, ...]:
        return tuple(self._levels)

    @property
    def bodies(self) -> tuple[Body, ...]:
        return tuple(self._bodies)

    def __len__(self) -> int:
        return len(self._levels)

    @property
    def top_body(self) -> Body | None:
        """The current top object, or ``None`` for an empty stack (the ground is the top)."""
        return self._bodies[-1] if self._bodies else None

    @property
    def top_uid(self) -> int:
        """The uid of what the next object lands on: the top body, or the ground."""
        return self._bodies[-1].uid if self._bodies else self.world.ground_uid

    @property
    def top_z(self) -> float:
        """Top of the stack's bounding box (collision shapes, planned poses); 0 when empty."""
        return self._top_z

    @property
    def support(self) -> SupportPolygon:
        """The polygon of support of the stack (see ``support_mode``), or the ground's."""
        if not self._levels:
            return self.ground
        if self.support_mode == "contacts":
            return self._levels[-1].support
        return self._footprints[-1]

    def push(self, level: Level, *, frozen: bool = True) -> Body:
        """Add ``level`` on top (loads its body at its planned pose, at rest)."""
        body = self.world.add(level.obj, definition=self.definition, pose=level.pose)
        if frozen:
            self.world.set_static(body, True)
        points = level.pose.transform_points(self.world.collision_vertices(body))
        self._levels.append(level)
        self._bodies.append(body)
        self._footprints.append(SupportPolygon.from_points(points))
        self._top_z = max(self._top_z, float(points[:, 2].max()))
        return body

    # -- state ----------------------------------------------------------------------------
    def freeze(self, frozen: bool) -> None:
        """Freeze (mass 0, no gravity, unmoved by contacts) or release every stack body."""
        for body in self._bodies:
            if self.world.is_static(body) != frozen:
                self.world.set_static(body, frozen)

    def reset(self) -> None:
        """Put every body back at its planned pose, at rest."""
        for body, level in zip(self._bodies, self._levels, strict=True):
            self.world.set_pose(body, level.pose)

    def shift_m(self) -> float:
        """Largest distance of a stack body's centre of mass from its planned position."""
        shifts = [
            float(np.linalg.norm(self.world.pose(body).position - level.pose.position))
            for body, level in zip(self._bodies, self._levels, strict=True)
        ]
        return max(shifts, default=0.0)


class Candidate:
    """An object under test: both definitions loaded, one active, the other parked.

    Starts with the convex definition active at its park position, frozen. Use
    :meth:`activate` to put a definition at a pose (the other is parked) and :meth:`remove`
    (or the context manager) to take both bodies out of the world.
    """

    def __init__(self, world: World, obj: ObjectDef) -> None:
        self.world = world
        self.obj = obj
        self.bodies: dict[str, Body] = {}
        for definition, position in PARK_POSITIONS_M.items():
            body = world.add(obj, definition=definition, pose=Pose(position, [0, 0, 0, 1]))
            world.set_static(body, True)
            self.bodies[definition] = body
        self.active_definition: Definition = "convex"

    @property
    def body(self) -> Body:
        """The body of the active definition."""
        return self.bodies[self.active_definition]

    def activate(self, definition: Definition, pose: Pose, *, dynamic: bool = True) -> Body:
        """Make ``definition`` the active body at ``pose`` (at rest); park the other one."""
        for name, body in self.bodies.items():
            if name != definition:
                self.world.set_static(body, True)
                self.world.set_pose(body, Pose(PARK_POSITIONS_M[name], [0, 0, 0, 1]))
        body = self.bodies[definition]
        self.world.set_pose(body, pose)
        self.world.set_static(body, not dynamic)
        self.active_definition = definition
        return body

    def remove(self) -> None:
        for body in self.bodies.values():
            self.world.remove(body)
        self.bodies.clear()

    def __enter__(self) -> Candidate:
        return self

    def __exit__(self, *exc: object) -> None:
        self.remove()


def level_from_placement(obj: ObjectDef, placement: Placement) -> Level:
    """The stack level of a placement whose ``extra`` records its support polygon."""
    support = placement.extra.get("support_polygon")
    polygon = SupportPolygon.from_dict(support) if support else SupportPolygon(np.zeros((0, 2)))
    return Level(obj=obj, pose=placement.pose, support=polygon)


def iter_levels(objects: Sequence[ObjectDef], placements: Sequence[Placement]) -> Iterator[Level]:
    """Stack levels of a plan's placements, bottom first."""
    for obj, placement in zip(objects, placements, strict=True):
        yield level_from_placement(obj, placement)


def mesh_top_z(obj: ObjectDef, pose: Pose) -> float:
    """Highest point of the object's full surface mesh at ``pose``, metres."""
    vertices = np.asarray(obj.load_mesh().vertices, dtype=float)
    return float(pose.transform_points(vertices)[:, 2].max())


def tower_height_m(objects: Sequence[ObjectDef], poses: Sequence[Pose]) -> float:
    """Top of the tower's bounding box: the highest point of any object's full mesh (0 if none)."""
    return max((mesh_top_z(o, p) for o, p in zip(objects, poses, strict=True)), default=0.0)
