"""Releasing a candidate on a tower in physics, every object dynamic, and judging the result.

The paper's ``valid_pose`` freezes the tower and asks only whether the new object comes to rest
on it. Here the whole tower stays dynamic while a candidate is released, so a placement that
topples, slides or pushes the objects below is rejected: robustness is checked in the loop, and
the planner's tower is the tower ``stackplan verify`` rebuilds.

One :class:`TowerSim` owns one physics world holding every object of the problem. Objects not in
the tower are parked far away and frozen; a tower is a :class:`TowerState` (its objects, their
settled poses, a saved physics state) so that any number of partial towers (a beam) live in one
world and a candidate is tried and undone exactly with pybullet's save/restore.

A candidate is cheap when it is obviously good or obviously bad: it is placed in contact
(conservative advancement on exact distances, so it never starts inside the tower) and the
simulation stops as soon as every object has been still for a few checks, or as soon as
something fell, slid or moved too far.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.physics import Body, Pose, SimParams, World
from stackplan.planning.convexparts import ConvexParts, collision_parts, contact_region
from stackplan.planning.landing import (
    HeightMap,
    LayeredHeightMap,
    surface_points,
    tower_heightmap,
)
from stackplan.planning.polygons import convex_hull_2d
from stackplan.planning.resting import RestingParams, SurfacePatch, top_patch

log = logging.getLogger(__name__)

_PARK_SPACING_M = 3.0
_PARK_HEIGHT_M = 20.0


@dataclass(frozen=True)
class ReleaseParams:
    """How a candidate is placed, released and judged in physics.

    Attributes
    ----------
    definition : {"convex", "full"}
        Collision definition of every object during the search.
    gap_m : float
        The candidate is placed this far above its first contact with the tower.
    max_steps : int
        Step cap of one release; a tower still moving then is rejected.
    check_every : int
        Steps between two looks at poses and velocities.
    settle_checks : int
        Consecutive still looks after which the tower counts as settled.
    settle_linear_m_s, settle_angular_rad_s : float
        Speeds under which an object is still.
    hold_steps : int
        Steps simulated after settling; nothing may creep during them.
    hold_creep_m : float
        Largest movement of any object allowed during the hold.
    max_shift_m : float
        Largest displacement of an object already in the tower.
    max_turn_deg : float
        Largest rotation of an object already in the tower.
    max_drop_m : float
        The candidate's centre of mass may not end further than this below where it was
        released (it fell off).
    max_rock_deg : float
        A candidate that turns more than this while settling has rolled off (fail early).
    screen_dynamic : int
        In a screening release only this many objects at the top of the tower are dynamic
        (0: all); screening ranks candidates cheaply, a complete release confirms them.
    screen_hold_steps : int
        Hold of a screening release.
    contact_band_m : float
        Corners of the collision parts this close to a supporting body count as contact points
        of the polygon of support.
    max_drift_m, max_drift_deg : float
        Caps on how far any object of the tower has moved and turned since it was placed,
        summed over all later releases (``stackplan verify`` measures motion from each
        object's own release to the end of the build).
    """

    definition: Literal["convex", "full"] = field(
        default="full", metadata={"help": "collision definition used in the search"}
    )
    gap_m: float = field(default=0.0005, metadata={"help": "release height above contact"})
    max_steps: int = field(default=360, metadata={"help": "step cap of one release"})
    check_every: int = field(default=8, metadata={"help": "steps between two checks"})
    settle_checks: int = field(default=3, metadata={"help": "still checks that mean settled"})
    settle_linear_m_s: float = field(default=0.004, metadata={"help": "still: linear speed"})
    settle_angular_rad_s: float = field(default=0.04, metadata={"help": "still: angular speed"})
    hold_steps: int = field(default=96, metadata={"help": "steps simulated after settling"})
    hold_creep_m: float = field(default=0.0005, metadata={"help": "creep allowed during hold"})
    max_shift_m: float = field(default=0.008, metadata={"help": "tower object displacement cap"})
    max_turn_deg: float = field(default=5.0, metadata={"help": "tower object rotation cap"})
    max_drop_m: float = field(default=0.03, metadata={"help": "candidate fall cap"})
    max_rock_deg: float = field(
        default=30.0, metadata={"help": "a candidate turning more than this has rolled off"}
    )
    screen_dynamic: int = field(
        default=2, metadata={"help": "tower objects left dynamic in screening (0: all)"}
    )
    screen_hold_steps: int = field(default=32, metadata={"help": "hold of a screening release"})
    contact_band_m: float = field(
        default=0.001, metadata={"help": "corners this close to a support count as contact"}
    )
    max_drift_m: float = field(
        default=0.008, metadata={"help": "cap on an object's displacement since its placement"}
    )
    max_drift_deg: float = field(
        default=8.0, metadata={"help": "cap on an object's rotation since its placement"}
    )

    def __post_init__(self) -> None:
        paramcheck.one_of(self, "definition", ("convex", "full"))
        paramcheck.integers(self, ("max_steps", "check_every", "settle_checks"), minimum=1)
        paramcheck.integers(self, ("hold_steps", "screen_dynamic", "screen_hold_steps"))
        paramcheck.numbers(
            self,
            (
                "gap_m",
                "settle_linear_m_s",
                "settle_angular_rad_s",
                "hold_creep_m",
                "max_shift_m",
                "max_turn_deg",
                "max_drop_m",
                "max_rock_deg",
                "contact_band_m",
                "max_drift_m",
                "max_drift_deg",
            ),
            strict=True,
        )
        paramcheck.typed(self)


@dataclass(frozen=True)
class NoiseParams:
    """Robustness in the loop: a placement must also stand when placed with small errors.

    The errors are drawn as ``stackplan verify`` draws them: x and y offsets from
    N(0, ``noise_mm``), a rotation vector with each component from N(0, ``noise_deg``); a pose
    that would enter the tower is raised until it does not, as a robot would.

    Attributes
    ----------
    trials : int
        Noisy releases per judged placement (0 switches the check off).
    noise_mm, noise_deg : float
        Standard deviations of the errors.
    min_standing : float
        Fraction of the noisy releases that must stand.
    judged : int
        How many of a layer's best placements are judged, in order, before giving up.
    max_rock_deg : float
        A noisy release also fails when the object itself turns more than this before it comes
        to rest (verify calls an object that turns 10 degrees "tipped").
    max_travel_m : float
        ... or when its centre of mass drops or slides more than this (verify: 10 mm).
    penetration_m : float
        Noisy poses entering the tower deeper than this are raised clear.
    max_speed_m_s : float
        A noisy release that has not settled by the step cap still passes if its fastest point
        moves slower than this (verify's "moving" threshold).
    max_steps : int
        Step cap of a noisy release. A longer cap lets a stone placed with an error rock longer
        before it is judged; measured, 720 instead of 360 let more fragile placements through
        (mean standing rate under noise 84 % instead of 90 % on the benchmark's 10-rock
        subsets) at the same mean count.
    screen : bool
        Noisy releases are screening releases (see :meth:`TowerSim.release`): the lower
        tower is frozen, which is much cheaper on a tall tower.
    """

    trials: int = field(default=0, metadata={"help": "noisy releases per placement (0: off)"})
    noise_mm: float = field(default=2.0, metadata={"help": "std of the x, y placement error"})
    noise_deg: float = field(default=2.0, metadata={"help": "std of the rotation error"})
    min_standing: float = field(
        default=1.0, metadata={"help": "fraction of noisy releases that must stand"}
    )
    judged: int = field(
        default=4, metadata={"help": "best placements judged under noise per layer"}
    )
    max_rock_deg: float = field(
        default=8.0, metadata={"help": "largest rotation of a noisily placed object"}
    )
    max_travel_m: float = field(
        default=0.008, metadata={"help": "largest drop or slide of a noisily placed object"}
    )
    penetration_m: float = field(
        default=0.001, metadata={"help": "deeper penetrations of a noisy pose are lifted clear"}
    )
    max_speed_m_s: float = field(
        default=0.005, metadata={"help": "a noisy release still moving slower passes"}
    )
    max_steps: int = field(default=360, metadata={"help": "step cap of a noisy release"})
    screen: bool = field(
        default=True, metadata={"help": "noisy releases freeze the lower tower (cheaper)"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("max_steps", "judged"), minimum=1)
        paramcheck.integers(self, ("trials",))
        paramcheck.numbers(self, ("min_standing",), maximum=1.0, strict=True)
        paramcheck.numbers(
            self,
            (
                "noise_mm",
                "noise_deg",
                "max_rock_deg",
                "max_travel_m",
                "penetration_m",
                "max_speed_m_s",
            ),
        )
        paramcheck.typed(self)


@dataclass(frozen=True)
class TowerState:
    """A partial tower: what is in it and where, as settled in physics.

    Attributes
    ----------
    object_ids : tuple of str
        Bottom first.
    poses : tuple of Pose
        Settled pose of each object in the current tower (they shift a little as the tower
        grows; a plan records each object's pose at the moment it was placed).
    placed_poses : tuple of Pose
        Settled pose of each object right after it was placed.
    interfaces : tuple of (k, 2) float
        Polygon of support under each object (world x, y).
    top : SurfacePatch or None
        Top patch of the highest object, world frame; None for the empty tower (the ground).
    top_z : float
        Highest point of the tower.
    state_id : int
        Saved physics state of this tower (-1 for the empty tower).
    heightmaps : tuple of HeightMap
        Top of each object where it was placed (its collision parts), for landing tests.
    """

    object_ids: tuple[str, ...]
    poses: tuple[Pose, ...]
    placed_poses: tuple[Pose, ...]
    interfaces: tuple[np.ndarray, ...]
    top: SurfacePatch | None
    top_z: float
    state_id: int
    heightmaps: tuple[HeightMap, ...] = ()

    @property
    def count(self) -> int:
        return len(self.object_ids)

    def support(self, index: int) -> LayeredHeightMap:
        """What object ``index`` stands on: the objects below it (none: the ground)."""
        return LayeredHeightMap(self.heightmaps[:index])


@dataclass(frozen=True)
class Release:
    """The outcome of releasing a candidate on a tower.

    Attributes
    ----------
    stands : bool
        The tower, candidate included, came to rest within the limits.
    complete : bool
        Every object was dynamic and the hold full length (not a screening release).
    reason : str
        ``"stands"`` or why not (``"fell"``, ``"rolled"``, ``"tower moved"``,
        ``"tower turned"``, ``"tower drifted"``, ``"unsettled"``, ``"creeps"``,
        ``"touches ground"``, ``"no contact"``).
    steps : int
        Simulation steps spent.
    pose : Pose
        The candidate's pose at rest (or where it was when judged).
    shift_m : float
        Largest displacement of an object already in the tower.
    turn_rad : float
        Largest rotation of an object already in the tower.
    rock_rad : float
        Rotation of the candidate between release and rest.
    drop_m, slide_m : float
        Downward and horizontal travel of the candidate's centre of mass from release to rest.
    kinetic_energy_j : float
        The candidate's kinetic energy when judged.
    speed_m_s : float
        Speed of the candidate's fastest point when judged (centre-of-mass speed plus angular
        speed times half its bounding-box diagonal, as ``stackplan verify`` measures it).
    support_xy : (k, 2) float
        Polygon of support under the candidate (world x, y).
    normals : (n, 3) float
        Contact normals under the candidate, pointing up into it.
    forces : (n,) float
        Their normal forces.
    state : TowerState or None
        The tower with the candidate, when the release stood and was asked to be kept.
    """

    stands: bool
    complete: bool
    reason: str
    steps: int
    pose: Pose
    shift_m: float
    turn_rad: float
    rock_rad: float
    drop_m: float
    slide_m: float
    kinetic_energy_j: float
    speed_m_s: float
    support_xy: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    state: TowerState | None = None


@dataclass(frozen=True)
class _Touch:
    """Contact of one body with what is below it, at one moment.

    Attributes
    ----------
    points : (n, 2) float
        Horizontal positions of contact points (the engine's and the geometric region's).
    normals : (m, 3) float
        The engine's contact normals, pointing up into the body.
    forces : (m,) float
        Their normal forces.
    on_ground : bool
    """

    points: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    on_ground: bool


def _support(touches: Sequence[_Touch]) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Polygon of support (x, y), normals, forces and ground contact of gathered touches.

    Normals and forces come from the last touch (the state at rest); points from all.
    """
    if not touches:
        return np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0), False
    points = np.vstack([t.points for t in touches])
    last = touches[-1]
    on_ground = any(t.on_ground for t in touches)
    if len(points) == 0:
        return np.zeros((0, 2)), last.normals, last.forces, on_ground
    # the same corners seen at every look of the hold: merge them on a 0.1 mm grid
    xy = np.unique(np.round(points[:, :2] / 1e-4), axis=0) * 1e-4
    return convex_hull_2d(xy, tolerance_m=1e-4), last.normals, last.forces, on_ground


def _fastest_point_speed(world: World, body: Body) -> float:
    linear, angular = world.velocity(body)
    half_diagonal = 0.5 * float(np.linalg.norm(body.obj.extents_m))
    return float(np.linalg.norm(linear) + np.linalg.norm(angular) * half_diagonal)


def _angle_between(a: Rotation, b: Rotation) -> float:
    return float((a.inv() * b).magnitude())


class TowerSim:
    """Physics for a tower search: one world with every object, parked until placed.

    Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    objects : sequence of ObjectDef
        Every object the search may place.
    simulation : SimParams
    params : ReleaseParams
    surfaces : RestingParams
        How the top patch of the tower is measured (as for resting poses).
    """

    def __init__(
        self,
        objects: Sequence[ObjectDef],
        *,
        simulation: SimParams | None = None,
        params: ReleaseParams | None = None,
        surfaces: RestingParams | None = None,
    ) -> None:
        self.params = params or ReleaseParams()
        self.surfaces = surfaces or RestingParams()
        self.world = World(simulation)
        self.objects = {obj.id: obj for obj in objects}
        self.bodies: dict[str, Body] = {}
        self._hulls: dict[str, np.ndarray] = {}
        self._parked: dict[str, Pose] = {}
        self._parts: dict[str, ConvexParts] = {}
        self._points: dict[str, np.ndarray] = {}
        for index, obj in enumerate(objects):
            park = Pose([_PARK_SPACING_M * (index + 1), 0.0, _PARK_HEIGHT_M], [0, 0, 0, 1])
            body = self.world.add(obj, definition=self.params.definition, pose=park)
            self.world.set_static(body, True)
            self.bodies[obj.id] = body
            self._parked[obj.id] = park
            mesh = obj.load_mesh()
            self._hulls[obj.id] = np.asarray(mesh.convex_hull.vertices, dtype=float)
            self._parts[obj.id] = collision_parts(obj, self.params.definition)
            self._points[obj.id] = surface_points(mesh)
        self._states: set[int] = set()
        self.steps_total = 0
        self.releases_total = 0

    # -- lifetime -------------------------------------------------------------------------
    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> TowerSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def forget(self, state: TowerState) -> None:
        """Free the saved physics state of a tower no longer needed."""
        if state.state_id in self._states:
            self.world.remove_state(state.state_id)
            self._states.discard(state.state_id)

    # -- geometry -------------------------------------------------------------------------
    def hull_vertices(self, object_id: str) -> np.ndarray:
        """(n, 3) float: convex hull vertices of the object's full mesh, object frame."""
        return self._hulls[object_id]

    def surface_points(self, object_id: str) -> np.ndarray:
        """(p, 3) float: surface points of the object, object frame."""
        return self._points[object_id]

    def heightmap(self, state: TowerState) -> LayeredHeightMap:
        """Height map of the top of ``state``'s tower (its objects' collision parts)."""
        return state.support(state.count)

    def empty(self) -> TowerState:
        """The empty tower: the ground."""
        return TowerState((), (), (), (), None, 0.0, -1)

    def _activate(
        self, state: TowerState, candidate: str | None, frozen: Sequence[str] = ()
    ) -> None:
        """Make the world hold exactly ``state`` (plus ``candidate`` dynamic, if given), with
        the tower objects in ``frozen`` static."""
        if candidate is not None and candidate in state.object_ids:
            raise ParameterError(f"object {candidate!r} is already in the tower")
        wanted = set(state.object_ids) - set(frozen)
        if candidate is not None:
            wanted.add(candidate)
        for object_id, body in self.bodies.items():
            dynamic = object_id in wanted
            if dynamic == self.world.is_static(body):
                self.world.set_static(body, not dynamic)
        if state.state_id >= 0:
            self.world.restore_state(state.state_id)
        else:
            for object_id, body in self.bodies.items():
                self.world.set_pose(body, self._parked[object_id])

    def drop_pose(
        self, state: TowerState, object_id: str, rotation: Rotation, xy: Sequence[float]
    ) -> Pose:
        """The lowest pose with ``rotation`` over ``xy`` that stays ``gap_m`` clear of the tower.

        Conservative advancement: the exact distance to the tower is a lower bound of the
        vertical clearance, so moving down by it never enters an object.
        """
        hull = rotation.apply(self._hulls[object_id])
        bottom = float(hull[:, 2].min())
        gap = self.params.gap_m
        x, y = float(xy[0]), float(xy[1])
        z = max(state.top_z + 0.01, 0.0) - bottom + gap
        if state.count == 0:
            return Pose([x, y, gap - bottom], rotation.as_quat())
        self._activate(state, None)
        body = self.bodies[object_id]
        tower = [self.bodies[i] for i in state.object_ids]
        quaternion = rotation.as_quat()
        reach = 0.1
        for _ in range(60):
            self.world.set_pose(body, Pose([x, y, z], quaternion))
            ground = z + bottom
            distance = min(
                [ground] + [self.world.closest_distance(body, other, reach) for other in tower]
            )
            if distance <= gap * 1.2:
                break
            z -= distance - gap
        return Pose([x, y, z], quaternion)

    # -- release --------------------------------------------------------------------------
    def release(
        self,
        state: TowerState,
        object_id: str,
        pose: Pose,
        *,
        keep: bool,
        screen: bool = False,
        max_steps: int | None = None,
    ) -> Release:
        """Release ``object_id`` at ``pose`` on ``state`` and judge the tower.

        Normally every object is dynamic and the hold is ``hold_steps`` long: the result is
        *complete*. With ``screen`` only the top ``screen_dynamic`` objects of the tower move
        (the rest is frozen, which makes a step much cheaper on a tall tower) and the hold is
        ``screen_hold_steps``: a quick look to rank candidates, to be confirmed by a complete
        release before the placement is accepted.

        With ``keep`` a standing result carries the new :class:`TowerState` (a saved state the
        caller must :meth:`forget` when done). ``max_steps`` overrides the step cap.
        """
        p = self.params
        step_cap = p.max_steps if max_steps is None else max_steps
        tower_ids = list(state.object_ids)
        frozen: list[str] = []
        hold_steps = p.hold_steps
        if screen and p.screen_dynamic and len(tower_ids) > p.screen_dynamic:
            frozen = tower_ids[: len(tower_ids) - p.screen_dynamic]
        if screen:
            hold_steps = min(hold_steps, p.screen_hold_steps)
        complete = not frozen and hold_steps == p.hold_steps
        self._activate(state, object_id, frozen)
        world = self.world
        body = self.bodies[object_id]
        world.set_pose(body, pose)
        tower = [self.bodies[i] for i in tower_ids]
        moving = tower[len(frozen) :]
        everyone = [*tower, body]
        start = [world.pose(b) for b in tower]
        start_positions = np.array([s.position for s in start[len(frozen) :]]).reshape(-1, 3)
        self.releases_total += 1
        steps = 0
        still = 0
        reason = "unsettled"
        max_turn = np.radians(p.max_turn_deg)
        max_rock = np.radians(p.max_rock_deg)
        while steps < step_cap:
            world.step(p.check_every)
            steps += p.check_every
            now = world.pose(body)
            if now.position[2] < pose.position[2] - p.max_drop_m:
                reason = "fell"
                break
            if _angle_between(pose.rotation, now.rotation) > max_rock:
                reason = "rolled"
                break
            if moving:
                positions = np.array([world.pose(b).position for b in moving])
                if np.linalg.norm(positions - start_positions, axis=1).max() > p.max_shift_m:
                    reason = "tower moved"
                    break
            calm = True
            for b in (*moving, body):
                linear, angular = world.velocity(b)
                if (
                    np.linalg.norm(linear) > p.settle_linear_m_s
                    or np.linalg.norm(angular) > p.settle_angular_rad_s
                ):
                    calm = False
                    break
            still = still + 1 if calm else 0
            if still >= p.settle_checks:
                reason = "settled"
                break
        # hold: nothing may creep. The engine's contacts are read at the start, the middle
        # and the end of the hold (its manifold refreshes its few points); the geometric
        # contact region at the end. A screening release measures only the candidate's
        # support and keeps the tower's other interfaces as they were.
        gathered: list[list[_Touch]] = [[] for _ in everyone]
        measured = [*moving, body] if keep and complete else [body]
        if reason == "settled":
            before = np.array([world.pose(b).position for b in (*moving, body)])
            marks = sorted({0, hold_steps // 2, hold_steps})
            done = 0
            for mark in marks:
                if mark > done:
                    world.step(mark - done)
                    steps += mark - done
                    done = mark
                for b in measured:
                    index = everyone.index(b)
                    touch = self._contacts_below(b, everyone[:index], geometric=mark == marks[-1])
                    gathered[index].append(touch)
            after = np.array([world.pose(b).position for b in (*moving, body)])
            if np.linalg.norm(after - before, axis=1).max() > p.hold_creep_m:
                reason = "creeps"
        else:
            gathered[-1].append(self._contacts_below(body, tower, geometric=False))
        self.steps_total += steps
        final = world.pose(body)
        ends = [world.pose(b) for b in tower]
        pairs = list(zip(start, ends, strict=True))
        shift = max((float(np.linalg.norm(e.position - s.position)) for s, e in pairs), default=0.0)
        turn = max((_angle_between(s.rotation, e.rotation) for s, e in pairs), default=0.0)
        rock = _angle_between(pose.rotation, final.rotation)
        if reason == "settled":
            if shift > p.max_shift_m:
                reason = "tower moved"
            elif turn > max_turn:
                reason = "tower turned"
            elif self._drifted(state, ends):
                reason = "tower drifted"
        support, normals, forces, on_ground = _support(gathered[-1])
        if reason == "settled" and state.count > 0 and on_ground:
            reason = "touches ground"
        if reason == "settled" and len(normals) == 0:
            reason = "no contact"
        stands = reason == "settled"
        new_state = None
        if stands and keep:
            interfaces = tuple(
                _support(rows)[0] if rows else state.interfaces[i]
                for i, rows in enumerate(gathered)
            )
            new_state = self._capture(state, object_id, final, interfaces)
        return Release(
            stands=stands,
            complete=complete,
            reason="stands" if stands else reason,
            steps=steps,
            pose=final,
            shift_m=shift,
            turn_rad=turn,
            rock_rad=rock,
            drop_m=max(0.0, float(pose.position[2] - final.position[2])),
            slide_m=float(np.linalg.norm(final.position[:2] - pose.position[:2])),
            kinetic_energy_j=world.kinetic_energy(body),
            speed_m_s=_fastest_point_speed(world, body),
            support_xy=support,
            normals=normals,
            forces=forces,
            state=new_state,
        )

    def noisy_standing(
        self,
        state: TowerState,
        object_id: str,
        pose: Pose,
        *,
        params: NoiseParams,
        rng: np.random.Generator,
    ) -> float:
        """Fraction of ``params.trials`` noisy releases of ``object_id`` near ``pose`` that stand.

        Stops early once the required fraction can no longer be reached.
        """
        if params.trials == 0:
            return 1.0
        allowed_failures = int(np.floor((1.0 - params.min_standing) * params.trials + 1e-9))
        failures = tried = 0
        max_rock = np.radians(params.max_rock_deg)
        for _ in range(params.trials):
            tried += 1
            offset = np.zeros(3)
            offset[:2] = rng.normal(0.0, params.noise_mm / 1000.0, size=2)
            error = Rotation.from_rotvec(rng.normal(0.0, np.radians(params.noise_deg), size=3))
            target = Pose.from_rotation(pose.position + offset, error * pose.rotation)
            lifted = self._lift_clear(state, object_id, target, params.penetration_m)
            result = self.release(
                state,
                object_id,
                lifted,
                keep=False,
                screen=params.screen,
                max_steps=params.max_steps,
            )
            # judged as verify judges: against the noisy target, not the pose lifted clear
            end = result.pose
            drop = max(0.0, float(target.position[2] - end.position[2]))
            slide = float(np.linalg.norm(end.position[:2] - target.position[:2]))
            turned = _angle_between(target.rotation, end.rotation)
            # a noisy placement that is still settling slowly at the step cap passes if it is
            # as still as verify asks at the end of a build
            slow = result.reason == "unsettled" and result.speed_m_s <= params.max_speed_m_s
            ok = (
                (result.stands or slow)
                and turned <= max_rock
                and drop <= params.max_travel_m
                and slide <= params.max_travel_m
            )
            if not ok:
                failures += 1
                if failures > allowed_failures:
                    break
        return 1.0 - failures / tried

    def _lift_clear(
        self, state: TowerState, object_id: str, pose: Pose, tolerance_m: float
    ) -> Pose:
        """Raise ``pose`` until the object enters nothing deeper than ``tolerance_m``."""
        self._activate(state, None)
        body = self.bodies[object_id]
        tower = [self.bodies[i] for i in state.object_ids]
        bottom = float(pose.rotation.apply(self._hulls[object_id])[:, 2].min())
        position = pose.position.copy()
        for _ in range(50):
            self.world.set_pose(body, Pose(position, pose.quaternion_xyzw))
            depth = max(
                [-(position[2] + bottom)]
                + [-self.world.closest_distance(body, other, 0.01) for other in tower]
            )
            if depth <= tolerance_m:
                break
            position[2] += depth + 0.5 * tolerance_m
        return Pose(position, pose.quaternion_xyzw)

    def _drifted(self, state: TowerState, ends: Sequence[Pose]) -> bool:
        """Whether an object has moved or turned too far since its own placement."""
        limit_turn = np.radians(self.params.max_drift_deg)
        for placed, now in zip(state.placed_poses, ends, strict=True):
            if float(np.linalg.norm(now.position - placed.position)) > self.params.max_drift_m:
                return True
            if _angle_between(placed.rotation, now.rotation) > limit_turn:
                return True
        return False

    def _contacts_below(self, body: Body, below: Sequence[Body], *, geometric: bool) -> _Touch:
        """Where ``body`` rests on the ground and on the bodies ``below``, now (with
        ``geometric``, the geometric contact region too; else the engine's points only).

        The engine tells which bodies touch and gives the normals and forces, but its contact
        manifold keeps at most four points per pair and, at rest, often only two: too few for
        a polygon of support. The region is therefore taken from the geometry
        (:func:`~stackplan.planning.convexparts.contact_region`): where the vertical gap
        between the two bodies' collision parts is within ``contact_band_m`` of the smallest
        (the engine may keep shapes a collision margin apart).
        """
        contacts = self.world.contacts(body)
        ground = self.world.ground_uid
        by_uid = {b.uid: b for b in below}
        keep = np.isin(contacts.body_b, [*by_uid, ground]) & (contacts.distance < 0.002)
        band = self.params.contact_band_m
        mine = self._parts[body.obj.id].placed(self.world.pose(body))
        points = [contacts.position_on_b[keep][:, :2]]
        for uid in np.unique(contacts.body_b[keep]) if geometric else ():
            if uid == ground:
                points.append(contact_region(mine, None, band_m=band))
            else:
                other = by_uid[int(uid)]
                theirs = self._parts[other.obj.id].placed(self.world.pose(other))
                points.append(contact_region(mine, theirs, band_m=band))
        return _Touch(
            points=np.vstack([np.zeros((0, 2)), *points]),
            normals=contacts.normal_on_b[keep],
            forces=contacts.normal_force[keep],
            on_ground=bool(np.any(contacts.body_b[keep] == ground)),
        )

    def _capture(
        self,
        state: TowerState,
        object_id: str,
        final: Pose,
        interfaces: tuple[np.ndarray, ...],
    ) -> TowerState:
        ids = (*state.object_ids, object_id)
        bodies = [self.bodies[i] for i in ids]
        poses = tuple(self.world.pose(b) for b in bodies)
        hull = final.transform_points(self._hulls[object_id])
        top = top_patch(
            hull,
            tolerance_m=self.surfaces.top_tolerance_m,
            max_tilt_rad=np.radians(self.surfaces.top_max_tilt_deg),
        )
        top_z = max(
            state.top_z,
            float(hull[:, 2].max()),
        )
        state_id = self.world.save_state()
        self._states.add(state_id)
        placed = tower_heightmap([self._parts[object_id].placed(final)])
        return TowerState(
            object_ids=ids,
            poses=poses,
            placed_poses=(*state.placed_poses, final),
            interfaces=interfaces,
            top=top,
            top_z=top_z,
            state_id=state_id,
            heightmaps=(*state.heightmaps, placed),
        )

    def masses(self, object_ids: Sequence[str]) -> np.ndarray:
        return np.array([self.objects[i].mass_kg for i in object_ids], dtype=float)
