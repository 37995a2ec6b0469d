"""A tower built in physics as a robot would build it, and measured.

Every object is dynamic (nothing is frozen, unlike the paper planner's validity tests). The
objects are placed one at a time at their targets, each released at rest and left to settle
before the next one comes; after the last one the tower is held a few more seconds. Each
object is measured against where it was meant to go (its *target*: the planned pose, plus the
placement error in a noisy build) and fails as:

* **fell**: its centre of mass ended more than ``displacement_mm`` below its target;
* **tipped**: it turned more than ``rotation_deg``;
* **slid**: its centre of mass ended more than ``displacement_mm`` away horizontally;
* **raised**: it ended more than ``displacement_mm`` above its target (it came to rest on
  something it should not have);
* **moving**: over the last half second of the hold (:data:`SPEED_WINDOW_S`) it still went
  somewhere: its net motion over that window (the displacement of its centre of mass plus its
  net rotation times its half diagonal), divided by the window, is above ``speed_mm_s``;
* **off tower**: it is not the first object, yet at some checkpoint it touched the ground: it
  lies beside the tower, not on it;
* **inside**: its planned pose lies deeper than ``displacement_mm`` inside the tower or the
  ground, so no robot could put it there (nominal build only).

The deviations are the largest seen at any checkpoint (after each object's settling time and
at the end), so an object that falls early and comes to rest somewhere is caught.

"Moving" is judged by net motion over a window, not by the speed at the last instant, because
a stone at rest is not still in the engine: resting on a few contact points of its rough base
it rocks in place between them, its velocity changing sign every few steps, so a sample of its
instantaneous speed can read 5 to 40 mm/s while it goes nowhere (the bound of its fastest
point multiplies a rocking rate of a few degrees per second by its half diagonal). Averaged
over a window many rocking periods long, that oscillation cancels to about a mm/s or less,
while a stone that is really on its way (sliding, rolling, creeping off an edge, a tower
slowly leaning over) keeps its speed over the window.

A target that lies inside the tower (the tower below may have settled a little, or a placement
error pushes the object into it) is resolved as a compliant robot would: the object is moved
the least way out until it just touches (:func:`stackplan.physics.clearance.push_clear`: up
out of the object below, sideways off a neighbour), released there and left to settle. The
shift is reported; the judgement is still against the target.

This module sits below the planners and the judge (:mod:`stackplan.verify`): both build towers
with it, the judge to say whether a plan stands, a planner to check a candidate the way the
judge will.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.clearance import push_clear
from stackplan.physics.pose import Pose
from stackplan.physics.world import Body, SimParams, World
from stackplan.planfile import Placement

#: The speed that says "moving" is the net motion over the last ``SPEED_WINDOW_S`` of the hold
#: (of any settling time; the calm stretch of a settling time cut short at rest), divided by
#: that time: a stone rocking in place moves nowhere over it, a creeping one does.
SPEED_WINDOW_S = 0.5


@dataclass(frozen=True)
class BuildParams:
    """How a tower is built, and when an object of it has failed.

    Attributes
    ----------
    definition : {"full", "convex"}
        Collision definition of every object ("full" is the precise one).
    settle_s : float
        Simulated time after each release before the next object is placed.
    hold_s : float
        Simulated time after the last object.
    displacement_mm : float
        An object whose centre of mass drops or moves horizontally farther than this since its
        release has fallen or slid.
    rotation_deg : float
        An object that turns farther than this since its release has tipped.
    speed_mm_s : float
        An object whose fastest point moved faster than this over the last
        :data:`SPEED_WINDOW_S` of the hold is still moving: its net motion over that window
        (displacement of the centre of mass plus net rotation times its half diagonal) divided
        by the window. Net motion, not the speed at the last instant, since a stone at rest
        rocks in place on its contact points (a high instantaneous speed that goes nowhere),
        while a sliding, rolling or creeping one keeps its speed over the window.
    penetration_mm : float
        A released object that penetrates the tower or the ground deeper than this is moved
        the least way out until it just touches (a robot cannot push an object into another).
    noise_mm : float
        Standard deviation of the horizontal placement error along x and along y.
    noise_deg : float
        Standard deviation of each component of the rotation error (a rotation vector in the
        world frame), degrees.
    trials : int
        Number of noisy builds when ``noise_mm`` or ``noise_deg`` is positive.
    """

    definition: Literal["full", "convex"] = field(
        default="full", metadata={"help": "collision definition of every object"}
    )
    settle_s: float = field(default=1.0, metadata={"help": "simulated seconds after each release"})
    hold_s: float = field(default=3.0, metadata={"help": "simulated seconds after the last object"})
    displacement_mm: float = field(
        default=10.0, metadata={"help": "largest allowed drop or slide of an object, mm"}
    )
    rotation_deg: float = field(
        default=10.0, metadata={"help": "largest allowed rotation of an object, degrees"}
    )
    speed_mm_s: float = field(
        default=5.0,
        metadata={
            "help": f"largest allowed net speed of any object over the last {SPEED_WINDOW_S:g} s "
            "of the hold, mm/s (net motion: a stone rocking in place goes nowhere, a sliding "
            "one does)"
        },
    )
    penetration_mm: float = field(
        default=1.0, metadata={"help": "deeper penetrations at release are pushed clear, mm"}
    )
    noise_mm: float = field(
        default=0.0, metadata={"help": "std of the horizontal placement error, mm"}
    )
    noise_deg: float = field(
        default=0.0, metadata={"help": "std of each rotation-error component, degrees"}
    )
    trials: int = field(default=20, metadata={"help": "noisy builds when noise is given"})

    def __post_init__(self) -> None:
        paramcheck.one_of(self, "definition", ("full", "convex"))
        paramcheck.numbers(
            self,
            ("settle_s", "hold_s", "displacement_mm", "rotation_deg", "speed_mm_s"),
            strict=True,
        )
        paramcheck.numbers(self, ("penetration_mm", "noise_mm", "noise_deg"))
        paramcheck.integers(self, ("trials",), minimum=1)
        paramcheck.typed(self)

    @property
    def noisy(self) -> bool:
        return self.noise_mm > 0 or self.noise_deg > 0


@dataclass(frozen=True)
class ObjectMotion:
    """How one object of the tower moved during a build.

    Distances are millimetres, angles degrees, all deviations from the object's target pose
    (planned pose plus placement error) and the largest seen at any checkpoint, except the
    ``*_from_plan`` values (final pose against the planned one), ``final_speed_mm_s`` and
    ``release_shift_mm`` (how far the object was moved at release to clear the tower).

    ``final_speed_mm_s`` is the net speed of the object's fastest point over the end of the
    build: its net motion over the last :data:`SPEED_WINDOW_S` of the hold (of the last
    settling time in a build stopped early; the calm stretch of one cut short at rest),
    centre-of-mass displacement plus net rotation times its half diagonal, divided by that
    time. It is what ``speed_mm_s`` bounds.
    """

    index: int
    object_id: str
    displacement_mm: float
    drop_mm: float
    rise_mm: float
    slide_mm: float
    rotation_deg: float
    final_speed_mm_s: float
    release_shift_mm: float
    offset_from_plan_mm: float
    rotation_from_plan_deg: float
    failure: str | None

    @property
    def stands(self) -> bool:
        return self.failure is None


@dataclass(frozen=True)
class BuildResult:
    motions: tuple[ObjectMotion, ...]
    height_m: float
    poses: tuple[Pose, ...]  # where each built object ended

    def stands(self, count: int) -> bool:
        """Every one of the ``count`` placements was built and none failed."""
        return len(self.motions) == count and all(m.stands for m in self.motions)


#: A build with a rest speed checks the speeds every ``REST_CHUNK_S`` of simulated time and ends
#: a settling time (or the hold) once everything has been at rest for ``REST_WINDOW_S``.
REST_CHUNK_S = 0.05
REST_WINDOW_S = 0.25
#: Such a build also ends a settling time once an object is this many times past the judge's
#: limits (``displacement_mm``, ``rotation_deg``): a stone 30 mm from its target or turned 30
#: degrees has fallen, and simulating it tumbling on for the rest of the second tells nothing.
FALLEN_FACTOR = 3.0


def _speed_mm_s(world: World, body: Body) -> float:
    """The instantaneous speed of the body's fastest point, bounded: centre-of-mass speed plus
    angular speed times half its diagonal, mm/s (the rest exit's measure)."""
    linear, angular = world.velocity(body)
    half_diagonal = 0.5 * float(np.linalg.norm(body.obj.extents_m))
    return float((np.linalg.norm(linear) + np.linalg.norm(angular) * half_diagonal) * 1000.0)


def _net_speed_mm_s(obj: ObjectDef, start: Pose, end: Pose, seconds: float) -> float:
    """The mean speed of the object's fastest point from ``start`` to ``end``, ``seconds``
    apart, bounded: net centre-of-mass displacement plus net rotation angle times half its
    diagonal, divided by ``seconds``, mm/s."""
    half_diagonal = 0.5 * float(np.linalg.norm(obj.extents_m))
    moved = float(np.linalg.norm(end.position - start.position))
    turned = float((end.rotation * start.rotation.inv()).magnitude())
    return (moved + turned * half_diagonal) * 1000.0 / seconds


def with_error(pose: Pose, error: tuple[np.ndarray, Rotation]) -> Pose:
    """``pose`` moved by a placement error (offset (3,) m, rotation in the world frame), as
    :func:`placement_errors` draws them."""
    offset, turn = error
    return Pose.from_rotation(pose.position + offset, turn * pose.rotation)


def rotation_deg(a: Rotation, b: Rotation) -> float:
    """The angle between two rotations, degrees."""
    return float(np.degrees((a * b.inv()).magnitude()))


def motion_of(
    index: int,
    obj: ObjectDef,
    pose: Pose,
    *,
    planned: Pose,
    speed_from: tuple[Pose, float],
    worst: np.ndarray,
    shift_m: float,
    grounded: bool,
    params: BuildParams,
    nominal: bool,
    finished: bool,
) -> ObjectMotion:
    """How object ``index`` of a build moved, and its verdict: ``pose`` is where it is now,
    ``speed_from`` its pose at the start of the speed window and the window's length (s),
    ``worst`` its largest drop, rise, slide (mm), rotation (deg) and distance (mm) from its
    target, ``shift_m`` how far it was pushed clear at release, ``grounded`` whether it touched
    the ground (not being the first). A build stopped early (not ``finished``) is mid-motion:
    only its final state says "moving". Any engine's build measures its objects with this."""
    start, seconds = speed_from
    speed = _net_speed_mm_s(obj, start, pose, seconds)
    drop, rise, slide, turn, distance = (float(v) for v in worst)
    shift_mm = shift_m * 1000.0
    if nominal and shift_mm > params.displacement_mm:
        failure: str | None = "inside"
    else:
        failure = classify(drop, rise, slide, turn, speed if finished else 0.0, params) or (
            "off tower" if grounded else None
        )
    return ObjectMotion(
        index=index,
        object_id=obj.id,
        displacement_mm=distance,
        drop_mm=drop,
        rise_mm=rise,
        slide_mm=slide,
        rotation_deg=turn,
        final_speed_mm_s=float(speed),
        release_shift_mm=shift_mm,
        offset_from_plan_mm=float(np.linalg.norm(pose.position - planned.position)) * 1000.0,
        rotation_from_plan_deg=rotation_deg(pose.rotation, planned.rotation),
        failure=failure,
    )


def classify(
    drop_mm: float,
    rise_mm: float,
    slide_mm: float,
    rotation_deg: float,
    speed_mm_s: float,
    p: BuildParams,
) -> str | None:
    if drop_mm > p.displacement_mm:
        return "fell"
    if rotation_deg > p.rotation_deg:
        return "tipped"
    if slide_mm > p.displacement_mm:
        return "slid"
    if rise_mm > p.displacement_mm:
        return "raised"
    if speed_mm_s > p.speed_mm_s:
        return "moving"
    return None


class MeasuredBuild:
    """What a tower build does whatever engine moves its objects: each object released at its
    target (``placement``'s pose moved by its placement error) and pushed clear, left to
    settle, the worst deviation of every object from its target kept at each checkpoint, and
    each object's motion and verdict (:func:`motion_of`).

    An engine's build supplies :meth:`poses`, :meth:`settle` (which also sets
    :attr:`speed_window`), and the hooks :meth:`_release`, :meth:`_objects`,
    :meth:`_touches_ground` and :meth:`_height`.
    """

    def __init__(self, params: BuildParams, *, nominal: bool, time_step_s: float) -> None:
        self.params, self.nominal = params, nominal
        self.settle_steps = max(1, round(params.settle_s / time_step_s))
        self.hold_steps = max(1, round(params.hold_s / time_step_s))
        self.placements: list[Placement] = []
        self.targets: list[Pose] = []
        self.shifts: list[float] = []
        # per object: drop, rise, slide (mm), rotation (deg), distance (mm)
        self.worst: list[np.ndarray] = []
        self.grounded: list[bool] = []  # an object above the first touched the ground
        # the poses at the start of the last settling time's speed window, and its length (s)
        self.speed_window: tuple[tuple[Pose, ...], float] | None = None
        self.finished = False

    # -- the engine's part -----------------------------------------------------------------
    def poses(self) -> tuple[Pose, ...]:
        """Where every object placed so far is now."""
        raise NotImplementedError

    def settle(self, steps: int) -> None:
        """Simulate ``steps`` steps; keep in :attr:`speed_window` the poses at the start of
        the window the speeds are measured over and its length."""
        raise NotImplementedError

    def _release(self, obj: ObjectDef, target: Pose) -> float:
        """Put ``obj`` into the tower at ``target``, pushed clear of what it penetrates deeper
        than ``penetration_mm``; how far it was moved, metres."""
        raise NotImplementedError

    def _objects(self) -> list[ObjectDef]:
        """The objects placed so far, in order."""
        raise NotImplementedError

    def _touches_ground(self, index: int) -> bool:
        raise NotImplementedError

    def _height(self) -> float:
        """The height of the tower now, metres."""
        raise NotImplementedError

    # -- the build -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.placements)

    def checkpoint(self) -> bool:
        """Update the worst motions; True when some object has failed."""
        failed = False
        for i, pose in enumerate(self.poses()):
            delta = (pose.position - self.targets[i].position) * 1000.0
            turn = rotation_deg(pose.rotation, self.targets[i].rotation)
            self.worst[i] = np.maximum(
                self.worst[i],
                [-delta[2], delta[2], np.hypot(delta[0], delta[1]), turn, np.linalg.norm(delta)],
            )
            failed |= classify(*self.worst[i][:4], 0.0, self.params) is not None
            if i > 0 and not self.grounded[i] and self._touches_ground(i):
                self.grounded[i] = True
            failed |= self.grounded[i]
        return failed

    def place(
        self,
        placement: Placement,
        obj: ObjectDef,
        error: tuple[np.ndarray, Rotation] | None = None,
    ) -> bool:
        """Release ``obj`` at its target (``placement``'s pose moved by ``error``), let the
        tower settle, and say whether every object still stands."""
        target = placement.pose if error is None else with_error(placement.pose, error)
        shift = self._release(obj, target)
        self.placements.append(placement)
        self.targets.append(target)
        self.shifts.append(shift)
        self.worst.append(np.zeros(5))
        self.grounded.append(False)
        self.finished = False
        self.settle(self.settle_steps)
        return not self.checkpoint()

    def hold(self) -> bool:
        """The hold after the last object; whether every object still stands."""
        self.settle(self.hold_steps)
        failed = self.checkpoint()
        self.finished = True
        return not failed

    def stands(self) -> bool:
        """Every object placed so far stands (after the hold, if it has been held)."""
        return self.result().stands(len(self))

    def result(self) -> BuildResult:
        """What the build measured: each object's motion, the height, the final poses."""
        poses = self.poses()
        # every placement settles, so a build with objects has a speed window
        starts, seconds = self.speed_window if self.speed_window is not None else ((), 0.0)
        motions = tuple(
            motion_of(
                i,
                obj,
                pose,
                planned=self.placements[i].pose,
                speed_from=(starts[i], seconds),
                worst=self.worst[i],
                shift_m=self.shifts[i],
                grounded=self.grounded[i],
                params=self.params,
                nominal=self.nominal,
                finished=self.finished,
            )
            for i, (obj, pose) in enumerate(zip(self._objects(), poses, strict=True))
        )
        return BuildResult(motions=motions, height_m=self._height(), poses=poses)


class TowerBuild(MeasuredBuild):
    """A build in progress: objects placed one at a time into a world of their own, each left to
    settle, as the judge builds a plan, with every motion measured against its target.

    :func:`build_tower` is one of these run through a whole plan. A planner that checks many towers
    on the same lower tower keeps one alive: :meth:`mark` saves the state of the build (the
    world's and the measurements'), and :meth:`rewind` goes back to it, removing the objects
    placed since. pybullet's ``restoreState`` does not restore every cache of the engine, so a
    build continued from a rewound state ends within about a millimetre of a build from the
    ground up, not bit for bit.

    ``nominal`` marks a build without placement errors (its releases too deep in the tower
    fail as ``"inside"``). A positive ``rest_speed_mm_s`` ends each settling time and the hold
    early, once every object's instantaneous speed has been below that for
    :data:`REST_WINDOW_S`, or once an object has fallen far past the judge's limits
    (:data:`FALLEN_FACTOR`) (a planner's screen; the judge always runs the full times); the
    speeds that say "moving" are then measured over that calm stretch.
    """

    def __init__(
        self,
        params: BuildParams,
        simulation: SimParams,
        *,
        nominal: bool = True,
        rest_speed_mm_s: float = 0.0,
    ) -> None:
        super().__init__(params, nominal=nominal, time_step_s=simulation.time_step_s)
        self.simulation, self.rest_speed_mm_s = simulation, rest_speed_mm_s
        self.world = World(simulation)
        self.bodies: list[Body] = []

    def __enter__(self) -> TowerBuild:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.world.close()

    def poses(self) -> tuple[Pose, ...]:
        """Where every object placed so far is now."""
        return tuple(self.world.pose(body) for body in self.bodies)

    def settle(self, steps: int) -> None:
        """``steps`` steps, or fewer once everything has rested for the rest window.

        Keeps in :attr:`speed_window` the poses at the start of the speed window that
        :meth:`result` measures the speeds over: the last :data:`SPEED_WINDOW_S` (the whole
        time when shorter), or the calm stretch of a settling time cut short at rest.
        """
        world, time_step_s = self.world, self.simulation.time_step_s
        window = max(1, round(SPEED_WINDOW_S / time_step_s))
        if self.rest_speed_mm_s <= 0:
            lead = max(0, steps - window)
            world.step(lead)
            self.speed_window = (self.poses(), (steps - lead) * time_step_s)
            world.step(steps - lead)
            return
        chunk = max(1, round(REST_CHUNK_S / time_step_s))
        needed = max(1, round(REST_WINDOW_S / REST_CHUNK_S))
        # (steps done, poses) at the chunks' ends, back to the speed window's start at least
        ends: deque[tuple[int, tuple[Pose, ...]]] = deque(
            [(0, self.poses())], maxlen=max(needed, math.ceil(window / chunk)) + 2
        )
        calm = 0
        done = 0
        while done < steps:
            count = min(chunk, steps - done)
            world.step(count)
            done += count
            fastest = max(_speed_mm_s(world, b) for b in self.bodies)
            calm = calm + 1 if fastest < self.rest_speed_mm_s else 0
            ends.append((done, self.poses()))
            if calm >= needed:
                start, poses = ends[-1 - needed]
                self.speed_window = (poses, (done - start) * time_step_s)
                return
            if self._fallen(ends[-1][1]):
                break
        start, poses = ends[0]
        for end in ends:
            if end[0] <= done - window:
                start, poses = end
        self.speed_window = (poses, (done - start) * time_step_s)

    def _fallen(self, poses: Sequence[Pose]) -> bool:
        """Is some object :data:`FALLEN_FACTOR` times past the judge's limits? (Asked every
        :data:`REST_CHUNK_S`: the turn is read off the quaternions, ``2 acos |q . t|``, without
        making rotations.)"""
        far_m = FALLEN_FACTOR * self.params.displacement_mm / 1000.0
        # turned farther than far_deg: the quaternions' |dot| below cos(far_deg / 2)
        near_dot = math.cos(math.radians(FALLEN_FACTOR * self.params.rotation_deg) / 2.0)
        return any(
            np.linalg.norm(pose.position - target.position) > far_m
            or abs(float(np.dot(pose.quaternion_xyzw, target.quaternion_xyzw))) < near_dot
            for pose, target in zip(poses, self.targets, strict=True)
        )

    def _release(self, obj: ObjectDef, target: Pose) -> float:
        body = self.world.add(obj, definition=self.params.definition, pose=target)
        tolerance_m = self.params.penetration_mm / 1000.0
        shift = float(np.linalg.norm(push_clear(self.world, body, tolerance_m=tolerance_m)))
        self.bodies.append(body)
        return shift

    def _objects(self) -> list[ObjectDef]:
        return [body.obj for body in self.bodies]

    def _touches_ground(self, index: int) -> bool:
        return bool(self.world.count_contacts(self.bodies[index], self.world.ground_uid))

    def _height(self) -> float:
        return max((float(self.world.aabb(b)[1, 2]) for b in self.bodies), default=0.0)

    def mark(self) -> BuildMark:
        """The state of the build now, to :meth:`rewind` to (:meth:`forget` it when done)."""
        return BuildMark(
            state=self.world.save_state(),
            count=len(self.bodies),
            worst=tuple(w.copy() for w in self.worst),
            grounded=tuple(self.grounded),
            speed_window=self.speed_window,
            finished=self.finished,
        )

    def rewind(self, mark: BuildMark) -> None:
        """Back to ``mark``: the objects placed since are removed, the rest as they were."""
        count = mark.count
        for body in self.bodies[count:]:
            self.world.remove(body)
        for items in (self.placements, self.bodies, self.targets, self.shifts):
            del items[count:]
        self.world.restore_state(mark.state)
        self.worst = [w.copy() for w in mark.worst]
        self.grounded = list(mark.grounded)
        self.speed_window = mark.speed_window
        self.finished = mark.finished

    def forget(self, mark: BuildMark) -> None:
        self.world.remove_state(mark.state)


@dataclass(frozen=True)
class BuildMark:
    """A saved state of a :class:`TowerBuild` (see :meth:`TowerBuild.mark`)."""

    state: int
    count: int
    worst: tuple[np.ndarray, ...]
    grounded: tuple[bool, ...]
    speed_window: tuple[tuple[Pose, ...], float] | None
    finished: bool


def build_tower(
    placements: Sequence[Placement],
    objects: Sequence[ObjectDef],
    params: BuildParams,
    simulation: SimParams,
    *,
    errors: Sequence[tuple[np.ndarray, Rotation]] | None = None,
    stop_on_failure: bool = False,
    rest_speed_mm_s: float = 0.0,
) -> BuildResult:
    """Place the plan's objects one at a time and measure how far each ends from its target.

    ``errors`` gives each placement's (horizontal offset (3,) m, rotation error) or ``None``
    for the nominal build. With ``stop_on_failure`` the build ends at the first checkpoint
    where an object has failed (enough for a standing rate). ``rest_speed_mm_s``: see
    :class:`TowerBuild`.
    """
    with TowerBuild(
        params, simulation, nominal=errors is None, rest_speed_mm_s=rest_speed_mm_s
    ) as build:
        return run_build(build, placements, objects, errors, stop_on_failure=stop_on_failure)


def run_build(
    build: MeasuredBuild,
    placements: Sequence[Placement],
    objects: Sequence[ObjectDef],
    errors: Sequence[tuple[np.ndarray, Rotation]] | None,
    *,
    stop_on_failure: bool,
) -> BuildResult:
    """Place ``placements`` on ``build`` one at a time (with ``errors``, or none), hold the
    tower unless a failure stopped it (``stop_on_failure``), and measure it."""
    for index, (placement, obj) in enumerate(zip(placements, objects, strict=True)):
        error = None if errors is None else errors[index]
        if not build.place(placement, obj, error) and stop_on_failure:
            break
    else:
        build.hold()
    return build.result()


def build_stands(
    placements: Sequence[Placement],
    objects: Sequence[ObjectDef],
    params: BuildParams,
    simulation: SimParams,
    *,
    errors: Sequence[tuple[np.ndarray, Rotation]] | None = None,
    rest_speed_mm_s: float = 0.0,
) -> bool:
    """Does the tower of ``placements`` stand when built as the judge builds a plan
    (nominally, or with the given placement ``errors``)? For planners that judge a partial
    tower the way the final verification will; stops at the first failure. A positive
    ``rest_speed_mm_s`` cuts each settling time and the hold short once the tower is at rest
    (see :func:`build_tower`): faster, and no longer exactly verify's build."""
    build = build_tower(
        placements,
        objects,
        params,
        simulation,
        errors=errors,
        stop_on_failure=True,
        rest_speed_mm_s=rest_speed_mm_s,
    )
    return build.stands(len(placements))


def placement_errors(
    count: int, params: BuildParams, rng: np.random.Generator
) -> list[tuple[np.ndarray, Rotation]]:
    """Random placement errors for ``count`` objects.

    Returns, per object, a horizontal offset ((3,) float, metres, z = 0) with each of x and y
    drawn from N(0, noise_mm) and a rotation error whose rotation vector (world frame) has each
    component drawn from N(0, noise_deg).
    """
    offsets = np.zeros((count, 3))
    offsets[:, :2] = rng.normal(0.0, params.noise_mm / 1000.0, size=(count, 2))
    rotvecs = rng.normal(0.0, np.radians(params.noise_deg), size=(count, 3))
    return [(offsets[i], Rotation.from_rotvec(rotvecs[i])) for i in range(count)]
