"""The paper's planner (section 4.2): sample_pose, valid_pose, cost_pose, next_best_pose_search.

Kept faithful on purpose: it is the baseline every other planner is compared against. The
places where the paper leaves a choice open are listed in ``docs/paper-interpretation.md``.

The three subroutines are separate functions over a :class:`~stackplan.physics.World`, a
:class:`~stackplan.planning.stack.Stack` and a :class:`~stackplan.planning.stack.Candidate`,
so other planners can reuse them. They change the world (poses, frozen flags); the search
wraps every candidate in :meth:`World.snapshot`, so a candidate leaves no trace.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.observation import Observation
from stackplan.physics.pose import Pose
from stackplan.physics.world import Body, SimParams, World
from stackplan.planfile import LayerRecord, Placement, Status
from stackplan.planning.base import PlanResult, ProgressCallback, ProgressEvent
from stackplan.planning.parallel import (
    ObjectEvaluator,
    ObjectTask,
    SerialEvaluator,
    make_evaluator,
)
from stackplan.planning.polygons import chebyshev_centre
from stackplan.planning.stack import Candidate, Level, Stack, SupportMode, ground_support
from stackplan.planning.support import SupportPolygon

log = logging.getLogger(__name__)

Orientation = Literal["euler", "so3"]


@dataclass(frozen=True)
class PaperParams:
    """Every parameter of the paper's planner, with the paper's value where it gives one.

    Attributes
    ----------
    n_samples : int
        Random poses tried per object and layer (paper: 10).
    epsilon_m : float
        Gap between the lowest point of the sampled object's bounding box and the top of the
        tower's bounding box (paper: 0.001 m).
    lambda_steps : int
        Consecutive steps with at least ``min_contacts`` contact points with the top of the
        tower after which the object counts as settled (paper: lambda = 1500).
    min_contacts : int
        Contact points with the top of the tower that count as resting (paper: 3).
    ke_stable_j : float
        E_k,stable: a settled object is stable if its kinetic energy is below this (the paper
        gives no value; see docs/paper-interpretation.md).
    valid_max_steps : int
        Step cap of the validity test so that it always ends (not in the paper).
    cost_steps : int
        The paper's "fixed number of iterations" of the cost simulation (no value given).
    beta1, beta2 : float
        Weights of the cost beta1 / A + beta2 * E (paper: 100 and 5).
    orientation : {"euler", "so3"}
        "euler": Euler angles uniform over [0, 2 pi)^3, as the paper; "so3": rotations
        uniform over SO(3).
    contact_distance_m : float
        A contact point counts only if the engine's signed distance is at most this (the
        engine also reports points that are about to touch).
    stack_support : {"footprint", "contacts"}
        What the paper's "polygon of support of the stack" is once the stack has an object:
        "footprint", the x-y convex hull of the top object's collision shape; "contacts", the
        contact polygon under the top object (its S from the cost simulation).
    ground_half_width_m : float
        Half width of the square of ground, centred on the origin, that is the polygon of
        support of the empty tower (the first object).
    max_layers : int or None
        Stop after this many objects (None: until nothing can be placed, as the paper).
    early_stop : bool
        Not the paper, off by default: end a candidate's simulations early. The validity test
        accepts an object once it has rested for ``settle_steps`` steps in a row (on at least
        ``min_contacts`` points, speeds below ``settle_speed_m_s`` and ``settle_spin_rad_s``,
        kinetic energy below ``ke_stable_j``) instead of waiting for ``lambda_steps``, and
        gives up as soon as ``lambda_steps`` can no longer be reached before
        ``valid_max_steps``; the cost simulation ends once the object has rested for
        ``settle_steps`` steps, or as soon as it touches the ground under a non-empty tower
        (it fell off; infinite cost). docs/paper-interpretation.md says when this changes a
        decision.
    settle_steps : int
        Early stop: steps in a row at rest that count as settled.
    settle_speed_m_s, settle_spin_rad_s : float
        Early stop: "at rest" means linear speed and angular speed below these.
    workers : int
        Processes that evaluate candidates, this one included (0: one per core). Any number
        gives the same plan (see :mod:`stackplan.planning.parallel`).
    """

    n_samples: int = field(
        default=10, metadata={"help": "random poses per object and layer (paper: 10)"}
    )
    epsilon_m: float = field(
        default=0.001,
        metadata={"help": "gap above the tower's bounding box, metres (paper: 0.001)"},
    )
    lambda_steps: int = field(
        default=1500, metadata={"help": "consecutive contact steps that mean settled (paper: 1500)"}
    )
    min_contacts: int = field(
        default=3, metadata={"help": "contact points with the top that mean resting (paper: 3)"}
    )
    ke_stable_j: float = field(
        default=1e-4,
        metadata={"help": "E_k,stable: kinetic energy (J) under which a settled object is stable"},
    )
    valid_max_steps: int = field(default=4500, metadata={"help": "step cap of the validity test"})
    cost_steps: int = field(default=480, metadata={"help": "steps of the cost simulation"})
    beta1: float = field(
        default=100.0, metadata={"help": "weight of 1 / support area (paper: 100)"}
    )
    beta2: float = field(default=5.0, metadata={"help": "weight of kinetic energy (paper: 5)"})
    orientation: Orientation = field(
        default="euler", metadata={"help": "'euler' (paper) or 'so3' orientation sampling"}
    )
    contact_distance_m: float = field(
        default=0.0005,
        metadata={"help": "a contact point counts if its signed distance (m) is at most this"},
    )
    stack_support: SupportMode = field(
        default="footprint",
        metadata={"help": "the stack's polygon of support: top object's footprint or contacts"},
    )
    ground_half_width_m: float = field(
        default=0.5, metadata={"help": "half width of the ground square the first object uses"}
    )
    max_layers: int | None = field(
        default=None, metadata={"help": "stop after this many objects (None: no limit)"}
    )
    early_stop: bool = field(
        default=False,
        metadata={"help": "end simulations once the object has settled or failed (not the paper)"},
    )
    settle_steps: int = field(
        default=60, metadata={"help": "early stop: steps in a row at rest that mean settled"}
    )
    settle_speed_m_s: float = field(
        default=0.002, metadata={"help": "early stop: linear speed (m/s) under which it rests"}
    )
    settle_spin_rad_s: float = field(
        default=0.02, metadata={"help": "early stop: angular speed (rad/s) under which it rests"}
    )
    workers: int = field(
        default=1,
        metadata={"help": "processes evaluating candidates (0: all cores); same plan for any"},
    )

    def __post_init__(self) -> None:
        paramcheck.integers(
            self,
            (
                "n_samples",
                "lambda_steps",
                "min_contacts",
                "valid_max_steps",
                "cost_steps",
                "settle_steps",
            ),
            minimum=1,
        )
        paramcheck.numbers(
            self,
            (
                "epsilon_m",
                "ke_stable_j",
                "beta1",
                "beta2",
                "ground_half_width_m",
                "settle_speed_m_s",
                "settle_spin_rad_s",
            ),
            strict=True,
        )
        paramcheck.numbers(self, ("contact_distance_m",), minimum=-math.inf)
        if self.valid_max_steps < self.lambda_steps:
            raise ParameterError(
                f"valid_max_steps ({self.valid_max_steps}) must be >= lambda_steps "
                f"({self.lambda_steps})"
            )
        paramcheck.one_of(self, "stack_support", ("footprint", "contacts"))
        paramcheck.one_of(self, "orientation", ("euler", "so3"))
        paramcheck.integers(self, ("max_layers",), minimum=1, optional=True)
        paramcheck.flags(self, ("early_stop",))
        paramcheck.integers(self, ("workers",), minimum=0)
        paramcheck.typed(self)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# -- sample_pose ---------------------------------------------------------------------------
def sample_orientation(rng: np.random.Generator, mode: Orientation = "euler") -> Rotation:
    """A random orientation: Euler angles uniform over [0, 2 pi)^3 (the paper) or uniform SO(3).

    The paper's angles are pybullet's (extrinsic x-y-z, ``getQuaternionFromEuler``).
    """
    if mode == "euler":
        return Rotation.from_euler("xyz", rng.uniform(0.0, 2.0 * np.pi, size=3))
    if mode == "so3":
        return Rotation.random(random_state=rng)
    raise ParameterError(f"orientation must be 'euler' or 'so3', got {mode!r}")


def pose_above(
    world: World,
    stack: Stack,
    body: Body,
    rotation: Rotation,
    *,
    params: PaperParams,
) -> Pose:
    """The closed-form position of section 4.2.2 for a given orientation; nothing is moved.

    The centre of mass goes over the geometric centroid of the stack's polygon of support and
    the lowest point of the body's axis-aligned bounding box ``epsilon_m`` above the top of the
    stack's bounding box. Both boxes are exact boxes of the collision shapes, and each shape is
    taken grown by the engine's collision margin, so the pose never touches the stack.
    """
    vertices = world.collision_vertices(body)
    lowest = float((vertices @ rotation.as_matrix().T)[:, 2].min())
    margin = world.params.collision_margin_m
    x, y = stack.support.centroid_xy
    z = stack.top_z + margin + params.epsilon_m + margin - lowest
    return Pose.from_rotation([x, y, z], rotation)


def sample_pose(
    world: World,
    stack: Stack,
    body: Body,
    *,
    rng: np.random.Generator,
    params: PaperParams,
) -> Pose:
    """Sample a pose of ``body`` above ``stack`` (section 4.2.2); the body is not moved.

    The orientation is drawn first (:func:`sample_orientation`), then the position follows in
    closed form (:func:`pose_above`).
    """
    rotation = sample_orientation(rng, params.orientation)
    return pose_above(world, stack, body, rotation, params=params)


# -- valid_pose ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Validity:
    """Outcome of :func:`valid_pose`.

    Attributes
    ----------
    valid : bool
    reason : str
        "stable", or why not: "left_support" (the centre of mass left the x-y bounds of the
        tower's polygon of support), "moving" (settled, but kinetic energy >= E_k,stable),
        "step_cap" (never settled within ``valid_max_steps``).
    steps : int
        Steps simulated.
    kinetic_energy_j : float
        Kinetic energy at the last step.
    """

    valid: bool
    reason: str
    steps: int
    kinetic_energy_j: float

    def __bool__(self) -> bool:
        return self.valid


def valid_pose(
    world: World,
    stack: Stack,
    body: Body,
    pose: Pose,
    *,
    params: PaperParams,
) -> Validity:
    """Does ``body`` at ``pose`` come to rest on top of the tower? (section 4.2.3)

    The tower is frozen (no gravity, unmoved by contacts) and the body falls under gravity.
    Fails as soon as the body's centre of mass leaves the x-y bounds of the tower's polygon of
    support; counts consecutive steps with at least ``min_contacts`` contact points with the
    top of the tower; when the count reaches ``lambda_steps`` the body is stable if its
    kinetic energy is below ``ke_stable_j``. Gives up after ``valid_max_steps``. The body is
    frozen before returning, as in the paper.

    With ``params.early_stop`` (not the paper) the body is accepted once it has rested for
    ``settle_steps`` steps in a row (read every ``REST_CHECK_STEPS`` steps) on at least
    ``min_contacts`` points with an upper bound of
    its kinetic energy below ``ke_stable_j`` (reason "stable", fewer steps), and the test ends
    as "step_cap" as soon as the count can no longer reach ``lambda_steps`` within
    ``valid_max_steps`` (the same verdict as the full run, earlier).
    """
    stack.freeze(True)
    world.set_pose(body, pose)
    world.set_static(body, False)
    (x_min, y_min), (x_max, y_max) = stack.support.bounds_xy
    top = stack.top_uid
    client = world.client
    step, position_of, contacts_of = (
        client.stepSimulation,
        client.getBasePositionAndOrientation,
        client.getContactPoints,
    )
    uid, min_contacts, reach = body.uid, params.min_contacts, params.contact_distance_m
    lambda_steps, cap = params.lambda_steps, params.valid_max_steps
    early, rest = params.early_stop, _RestTest(body, params)
    run = calm = 0
    result: Validity | None = None
    for n in range(1, cap + 1):
        step()
        x, y, _ = position_of(uid)[0]
        if not (x_min <= x <= x_max and y_min <= y <= y_max):
            result = Validity(False, "left_support", n, world.kinetic_energy(body))
            break
        touching = sum(1 for p in contacts_of(bodyA=uid, bodyB=top) if p[8] <= reach)
        run = run + 1 if touching >= min_contacts else 0
        if run >= lambda_steps:
            energy = world.kinetic_energy(body)
            stable = energy < params.ke_stable_j
            result = Validity(stable, "stable" if stable else "moving", n, energy)
            break
        if early:
            if n + lambda_steps - run > cap:  # the count cannot reach lambda before the cap
                result = Validity(False, "step_cap", n, world.kinetic_energy(body))
                break
            if not run:
                calm = 0
            elif n % REST_CHECK_STEPS == 0:
                calm = calm + REST_CHECK_STEPS if rest(client) else 0
                if calm >= params.settle_steps:
                    result = Validity(True, "stable", n, world.kinetic_energy(body))
                    break
    if result is None:
        result = Validity(False, "step_cap", params.valid_max_steps, world.kinetic_energy(body))
    world.set_static(body, True)
    return result


#: Early stop: velocities (and, in the cost simulation, ground contact) are read every this
#: many steps, not every step; a body counts as settled after ``settle_steps`` steps whose
#: readings all found it at rest.
REST_CHECK_STEPS = 5


class _RestTest:
    """Early stop: is the body at rest now (both speeds low, energy surely below E_k,stable)?

    The rotational energy is bounded by the largest principal moment times the squared
    angular speed, so an accepted body's kinetic energy is below ``ke_stable_j`` for sure.
    """

    def __init__(self, body: Body, params: PaperParams) -> None:
        self.uid = body.uid
        self.mass = body.obj.mass_kg
        self.inertia = float(np.max(body.obj.inertia_diagonal_kg_m2))
        self.speed2 = params.settle_speed_m_s**2
        self.spin2 = params.settle_spin_rad_s**2
        self.energy = params.ke_stable_j

    def __call__(self, client: Any) -> bool:
        (vx, vy, vz), (wx, wy, wz) = client.getBaseVelocity(self.uid)
        speed2, spin2 = vx * vx + vy * vy + vz * vz, wx * wx + wy * wy + wz * wz
        return (
            speed2 < self.speed2
            and spin2 < self.spin2
            and 0.5 * (self.mass * speed2 + self.inertia * spin2) < self.energy
        )


# -- cost_pose -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Cost:
    """Outcome of :func:`cost_pose`.

    Attributes
    ----------
    cost : float
        beta1 / A + beta2 * E; ``inf`` when the support has no area.
    support : SupportPolygon
        The object's polygon of support S: its contact points, projected to x-y.
    kinetic_energy_j : float
        E, the object's kinetic energy at the end of the cost simulation.
    pose : Pose
        Where the object came to rest (the pose a plan records).
    contacts : int
        Contact points counted in S.
    tower_shift_m : float
        Largest movement of a tower body from its planned pose during the simulation.
    steps : int
        Steps simulated (``cost_steps`` unless stopped early).
    ending : str
        "steps" (ran ``cost_steps``), or with ``early_stop``: "settled" (at rest for
        ``settle_steps``) or "fell" (touched the ground under a non-empty tower; cost ``inf``).
    """

    cost: float
    support: SupportPolygon
    kinetic_energy_j: float
    pose: Pose
    contacts: int
    tower_shift_m: float
    steps: int = 0
    ending: str = "steps"

    @property
    def support_area_m2(self) -> float:
        return self.support.area_m2


def pose_cost(area_m2: float, kinetic_energy_j: float, params: PaperParams) -> float:
    """The paper's cost beta1 / A + beta2 * E (``inf`` when A is 0)."""
    if area_m2 <= 0.0:
        return math.inf
    return params.beta1 / area_m2 + params.beta2 * kinetic_energy_j


def cost_pose(
    world: World,
    stack: Stack,
    candidate: Candidate,
    pose: Pose,
    *,
    params: PaperParams,
) -> Cost:
    """How good is ``pose`` for the candidate? (section 4.2.4)

    Sets the object to ``pose`` with its full definition, releases the tower (gravity on for
    the stack and the object), simulates ``cost_steps`` steps, projects the object's contact
    points with the top of the stack to x-y as its polygon of support S with area A (an object
    that fell off the top has none: A = 0 and the cost is infinite), and takes its
    kinetic energy E. Switches the object back to its convex definition (at its resting pose)
    before returning. The tower is left released; the search restores it by snapshot.

    With ``params.early_stop`` (not the paper) the simulation ends once the object has rested
    for ``settle_steps`` steps, or as soon as it touches the ground under a non-empty tower
    (it fell off: the cost is infinite).
    """
    body = candidate.activate("full", pose)
    stack.freeze(False)
    if params.early_stop:
        steps, ending = _settle(world, stack, body, params)
    else:
        world.step(params.cost_steps)
        steps, ending = params.cost_steps, "steps"
    points = world.contacts(body, stack.top_uid)
    touching = points.distance <= params.contact_distance_m
    support = SupportPolygon.from_points(points.position_on_b[touching])
    energy = world.kinetic_energy(body)
    rest = world.pose(body)
    shift = stack.shift_m()
    candidate.activate("convex", rest, dynamic=False)
    return Cost(
        cost=math.inf if ending == "fell" else pose_cost(support.area_m2, energy, params),
        support=support,
        kinetic_energy_j=energy,
        pose=rest,
        contacts=int(touching.sum()),
        tower_shift_m=shift,
        steps=steps,
        ending=ending,
    )


def _settle(world: World, stack: Stack, body: Body, params: PaperParams) -> tuple[int, str]:
    """Early stop of the cost simulation: steps taken and why it ended."""
    client, ground = world.client, world.ground_uid
    step, contacts_of = client.stepSimulation, client.getContactPoints
    uid, reach, on_tower = body.uid, params.contact_distance_m, len(stack) > 0
    rest = _RestTest(body, params)
    calm = 0
    for n in range(1, params.cost_steps + 1):
        step()
        if n % REST_CHECK_STEPS:
            continue
        if on_tower and any(p[8] <= reach for p in contacts_of(bodyA=uid, bodyB=ground)):
            return n, "fell"
        calm = calm + REST_CHECK_STEPS if rest(client) else 0
        if calm >= params.settle_steps:
            return n, "settled"
    return params.cost_steps, "steps"


# -- next_best_pose_search -----------------------------------------------------------------
@dataclass(frozen=True)
class Trial:
    """One candidate: the sampled pose and what the validity test and the cost said."""

    sample: int
    pose: Pose
    validity: Validity
    cost: Cost | None


def evaluate_candidate(
    world: World,
    stack: Stack,
    candidate: Candidate,
    pose: Pose,
    *,
    params: PaperParams,
) -> tuple[Validity, Cost | None]:
    """Test ``pose`` for the candidate: :func:`valid_pose`, then :func:`cost_pose` if valid.

    Runs inside :meth:`World.snapshot`: poses, velocities and frozen flags are exactly as
    before when it returns (the engine's contact bookkeeping is not; see
    :func:`evaluate_object` for results that depend on nothing evaluated before).
    """
    with world.snapshot():
        validity = valid_pose(world, stack, candidate.body, pose, params=params)
        cost = cost_pose(world, stack, candidate, pose, params=params) if validity else None
    return validity, cost


def try_candidate(
    world: World,
    stack: Stack,
    candidate: Candidate,
    *,
    rng: np.random.Generator,
    params: PaperParams,
) -> tuple[Pose, Validity, Cost | None]:
    """One iteration of the paper's inner loop: sample a pose, then evaluate it."""
    pose = sample_pose(world, stack, candidate.body, rng=rng, params=params)
    validity, cost = evaluate_candidate(world, stack, candidate, pose, params=params)
    return pose, validity, cost


def trial_placement(obj: ObjectDef, trial: Trial, layer: int) -> Placement:
    """The plan step of a costed candidate: its rest pose, cost and what the search saw."""
    cost = trial.cost
    assert cost is not None  # only costed trials are chosen
    return Placement(
        object_id=obj.id,
        pose=cost.pose,
        cost=cost.cost,
        support_area_m2=cost.support_area_m2,
        kinetic_energy_j=cost.kinetic_energy_j,
        extra={
            "layer": layer,
            "sample": trial.sample,
            "sampled_pose": trial.pose.to_dict(),
            "support_polygon": cost.support.to_dict(),
            "contacts": cost.contacts,
            "tower_shift_m": cost.tower_shift_m,
            "valid_steps": trial.validity.steps,
            "valid_kinetic_energy_j": trial.validity.kinetic_energy_j,
        },
    )


def evaluate_object(
    levels: Sequence[Level],
    obj: ObjectDef,
    rotations: Sequence[Rotation],
    *,
    params: PaperParams,
    simulation: SimParams | None = None,
    world: World | None = None,
    on_trial: Callable[[Trial], None] | None = None,
    offsets: Sequence[tuple[float, float]] | None = None,
) -> list[Trial]:
    """All candidates of one object on one stack: the paper's inner loop over samples.

    The world (``world`` after :meth:`World.reset`, or a new one) holds the stack (frozen, at
    its planned poses) and the object; each orientation becomes a pose by :func:`pose_above`
    and is evaluated in turn (:func:`valid_pose`, then :func:`cost_pose` if valid), the world
    restored after each to the state saved once before the first (the same as a
    :meth:`World.snapshot` around each, which would save it again every time; tested). The
    result depends on the arguments only
    (an empty world, nothing random), so objects can be evaluated in any order or in parallel
    with the same outcome. The engine keeps bookkeeping that a restored state does not undo
    (the order of its contact manifolds), which is why every object starts from an empty world.
    ``on_trial`` is called after each candidate (for progress displays). ``offsets`` (not the
    paper) moves each orientation's drop point off the centroid of the stack's polygon of
    support, in units of the radius of the largest circle inside it.
    """
    if world is None:
        with World(simulation) as fresh:
            return evaluate_object(
                levels,
                obj,
                rotations,
                params=params,
                world=fresh,
                on_trial=on_trial,
                offsets=offsets,
            )
    world.reset()
    trials = []
    stack = Stack(
        world,
        levels,
        ground=ground_support(params.ground_half_width_m),
        support_mode=params.stack_support,
    )
    if offsets is not None and len(offsets) != len(rotations):
        raise ParameterError(f"{len(offsets)} offsets given for {len(rotations)} orientations")
    radius = 0.0
    if offsets is not None:
        _, radius = chebyshev_centre(stack.support.vertices_xy)
    with Candidate(world, obj) as candidate, world.checkpoint() as restore:
        for sample, rotation in enumerate(rotations):
            pose = pose_above(world, stack, candidate.body, rotation, params=params)
            if offsets is not None:
                dx, dy = offsets[sample]
                pose = Pose.from_rotation(
                    pose.position + np.array([dx * radius, dy * radius, 0.0]), rotation
                )
            validity = valid_pose(world, stack, candidate.body, pose, params=params)
            cost = cost_pose(world, stack, candidate, pose, params=params) if validity else None
            restore()
            trials.append(Trial(sample, pose, validity, cost))
            if on_trial is not None:
                on_trial(trials[-1])
    return trials


def search_layer(
    levels: Sequence[Level],
    objects: Sequence[ObjectDef],
    *,
    rng: np.random.Generator,
    params: PaperParams,
    world: World | None = None,
    evaluator: ObjectEvaluator | None = None,
    layer: int = 0,
    progress: ProgressCallback | None = None,
) -> tuple[int | None, Trial | None, LayerRecord]:
    """One pass of the paper's outer loop: every object, ``n_samples`` candidates each.

    The orientations are drawn from ``rng`` object by object, sample by sample, as the paper's
    loop draws them, before anything is evaluated (evaluating draws nothing, so this is the
    loop's order); each object is then evaluated by :func:`evaluate_object`, in ``world`` one
    after the other or by ``evaluator`` (for example in several processes,
    :mod:`stackplan.planning.parallel`; the trials are the same). The candidate of least finite
    cost wins (ties go to the first in loop order, as ``cost < least_cost`` in the paper).

    Returns
    -------
    index : int or None
        Index into ``objects`` of the chosen object (None if no candidate had a finite cost).
    trial : Trial or None
        The chosen candidate.
    record : LayerRecord
    """
    start = time.perf_counter()
    total = len(objects) * params.n_samples
    tasks = [
        ObjectTask(
            levels=tuple(levels),
            obj=obj,
            rotations=tuple(
                sample_orientation(rng, params.orientation) for _ in range(params.n_samples)
            ),
        )
        for obj in objects
    ]
    tried = 0
    lowest = math.inf  # the least cost so far, for progress displays only

    def report(_index: int, trial: Trial) -> None:
        nonlocal tried, lowest
        tried += 1
        if trial.cost is not None:
            lowest = min(lowest, trial.cost.cost)
        if progress is not None:
            progress(
                ProgressEvent(
                    layer=layer,
                    candidates_tried=tried,
                    candidates_total=total,
                    best_cost=None if math.isinf(lowest) else lowest,
                    placed=len(levels),
                )
            )

    if evaluator is None:
        with SerialEvaluator(params, evaluate_object, world=world) as serial:
            results = serial.evaluate(tasks, on_trial=report)
    else:
        results = evaluator.evaluate(tasks, on_trial=report)

    best: Trial | None = None
    best_index: int | None = None
    least_cost = math.inf
    valid = steps = 0
    outcomes: dict[str, int] = {}
    for index, trials in enumerate(results):
        for trial in trials:
            outcomes[trial.validity.reason] = outcomes.get(trial.validity.reason, 0) + 1
            steps += trial.validity.steps + (trial.cost.steps if trial.cost is not None else 0)
            if trial.validity:
                valid += 1
                if trial.cost is not None and trial.cost.cost < least_cost:
                    least_cost = trial.cost.cost
                    best, best_index = trial, index
    record = LayerRecord(
        layer=layer,
        candidates=sum(len(trials) for trials in results),
        valid=valid,
        best_cost=None if best is None else least_cost,
        chosen=None if best_index is None else objects[best_index].id,
        seconds=time.perf_counter() - start,
        extra={"outcomes": dict(sorted(outcomes.items())), "steps": steps},
    )
    return best_index, best, record


def next_best_pose_search(
    objects: Sequence[ObjectDef],
    *,
    rng: np.random.Generator,
    params: PaperParams | None = None,
    simulation: SimParams | None = None,
    progress: ProgressCallback | None = None,
    evaluator: ObjectEvaluator | None = None,
) -> PlanResult:
    """The paper's greedy search (section 4.2.1).

    Each layer tries ``n_samples`` random poses of every remaining object, keeps the valid one
    of least cost and adds it to the tower; objects are used without replacement; the search
    ends when no candidate of any remaining object is valid (or all are placed, or
    ``max_layers`` is reached).

    Parameters
    ----------
    objects : sequence of ObjectDef
        The objects to stack, in the order the paper's loop visits them.
    rng : numpy.random.Generator
        Every random draw (the orientations) comes from it, in loop order.
    params : PaperParams
    simulation : SimParams
    progress : callable, optional
        Called with a :class:`ProgressEvent` after every candidate.
    evaluator : ObjectEvaluator, optional
        Evaluates the candidates (left open); it must have been made with ``params`` (its
        ``workers`` aside). By default one made for ``params.workers``
        (:func:`~stackplan.planning.parallel.make_evaluator`) for this search.
    """
    params = params or PaperParams()
    if evaluator is not None and replace(evaluator.params, workers=params.workers) != params:
        raise ParameterError("the evaluator was made with other planner parameters")
    if evaluator is None:
        with make_evaluator(params, evaluate_object, simulation=simulation) as own:
            return next_best_pose_search(
                objects,
                rng=rng,
                params=params,
                simulation=simulation,
                progress=progress,
                evaluator=own,
            )
    start = time.perf_counter()
    remaining = list(objects)
    levels: list[Level] = []
    placements: list[Placement] = []
    trace: list[LayerRecord] = []
    status = Status.NO_VALID_CANDIDATE
    while True:
        if not remaining:
            status = Status.ALL_PLACED
            break
        if params.max_layers is not None and len(levels) >= params.max_layers:
            status = Status.LIMIT_REACHED
            break
        layer = len(levels)
        index, trial, record = search_layer(
            levels,
            remaining,
            rng=rng,
            params=params,
            evaluator=evaluator,
            layer=layer,
            progress=progress,
        )
        trace.append(record)
        if index is None or trial is None or trial.cost is None:
            status = Status.NO_VALID_CANDIDATE
            break
        obj = remaining.pop(index)
        placement = trial_placement(obj, trial, layer)
        placements.append(placement)
        levels.append(Level(obj=obj, pose=placement.pose, support=trial.cost.support))
        log.info(
            "layer %d: placed %s (cost %.4g, %d of %d candidates valid, %.1f s)",
            layer,
            obj.id,
            placement.cost,
            record.valid,
            record.candidates,
            record.seconds,
        )
    return PlanResult(
        placements=tuple(placements),
        status=status,
        trace=tuple(trace),
        planning_seconds=time.perf_counter() - start,
    )


class GreedyPlanner:
    """The paper's planner behind the :class:`~stackplan.planning.base.Planner` interface."""

    name = "greedy"

    def __init__(
        self, params: PaperParams | None = None, *, simulation: SimParams | None = None
    ) -> None:
        self.params = params or PaperParams()
        self.simulation = simulation or SimParams()

    def parameters(self) -> dict[str, Any]:
        return self.params.to_dict()

    def plan(
        self,
        objects: Sequence[ObjectDef],
        *,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
        observed: Sequence[Observation] = (),
    ) -> PlanResult:
        if observed:
            raise ParameterError(
                "replan needs the contact planner: greedy cannot plan from an observed tower"
            )
        return next_best_pose_search(
            objects, rng=rng, params=self.params, simulation=self.simulation, progress=progress
        )


def make(*, simulation: SimParams | None = None, **parameters: Any) -> GreedyPlanner:
    """The registry's factory for ``greedy``: :class:`GreedyPlanner` of ``PaperParams``."""
    return GreedyPlanner(PaperParams(**parameters), simulation=simulation)
