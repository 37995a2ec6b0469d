"""A physics world that owns its own pybullet client.

Never the implicit global client: every :class:`World` holds a
``pybullet_utils.bullet_client.BulletClient`` in DIRECT mode and closes it explicitly, so several
worlds live side by side in one process and in worker processes.

Fixed definitions (:class:`~stackplan.assets.ObjectDef`) are kept apart from simulation state
(poses and velocities, held by the engine and read through this class).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import PhysicsError
from stackplan.physics.bullet import BulletClient, pybullet, quiet
from stackplan.physics.pose import Pose

Definition = Literal["convex", "full"]


@dataclass(frozen=True)
class SimParams:
    """Parameters of the physics world (the original implementation's values).

    Attributes
    ----------
    gravity_m_s2 : float
        Magnitude of gravity along -z.
    time_step_s : float
        Fixed simulation step.
    solver_iterations : int
        Constraint solver iterations per step (pybullet's default is 50).
    ground_friction, ground_restitution : float
        Contact parameters of the ground plane (the engine multiplies the friction with the
        object's, so 0.8 on 0.8 grips like 0.64, as rock on rock).
    collision_margin_m : float
        Bullet's collision margin of each object's own collision shape. Bullet inflates a
        convex shape by its margin (pybullet's default is 1 mm), so two resting meshes float
        2 mm apart; 0 makes the collision surface the mesh itself. It reaches an object of one
        convex shape only: the parts of a compound (an object of several convex parts, as
        every scanned stone is) keep the loader's 1 mm.
    polyhedral_contacts : bool
        Load convex shapes with their polyhedral features (pybullet's
        ``URDF_INITIALIZE_SAT_FEATURES``): face-on-face contacts are clipped polygons (a box on
        a box touches at its four corners) instead of points gathered step by step by GJK.
    """

    gravity_m_s2: float = field(default=9.81, metadata={"help": "gravity along -z, m/s^2"})
    time_step_s: float = field(default=1.0 / 240.0, metadata={"help": "simulation step, s (1/240)"})
    solver_iterations: int = field(
        default=50, metadata={"help": "constraint solver iterations per step"}
    )
    ground_friction: float = field(
        default=0.8, metadata={"help": "friction of the ground (multiplied by the object's)"}
    )
    ground_restitution: float = field(default=0.1, metadata={"help": "restitution of the ground"})
    collision_margin_m: float = field(
        default=0.0,
        metadata={
            "help": "Bullet's margin around an object's collision shape, m (0: none; the parts "
            "of a multi-part object keep 1 mm)"
        },
    )
    polyhedral_contacts: bool = field(
        default=False,
        metadata={"help": "clip face-on-face contacts to polygons (pybullet's SAT features)"},
    )

    def __post_init__(self) -> None:
        paramcheck.numbers(self, ("time_step_s",), maximum=0.1, strict=True)
        paramcheck.numbers(self, ("gravity_m_s2", "ground_friction"))
        paramcheck.numbers(self, ("ground_restitution",), maximum=1.0)
        paramcheck.integers(self, ("solver_iterations",), minimum=1)
        paramcheck.numbers(self, ("collision_margin_m",), maximum=0.01)
        paramcheck.typed(self)


@dataclass(frozen=True)
class Body:
    """Handle of one object loaded in a world."""

    uid: int
    obj: ObjectDef
    definition: str


@dataclass(frozen=True)
class Contacts:
    """Contact points between two bodies (or a body and anything), world frame.

    Attributes
    ----------
    position_on_b : (n, 3) float
    normal_on_b : (n, 3) float
        Contact normal pointing from B towards A.
    normal_force : (n,) float
    distance : (n,) float
        Signed distance (negative is penetration).
    body_b : (n,) int
        The other body's uid for each point.
    """

    position_on_b: np.ndarray
    normal_on_b: np.ndarray
    normal_force: np.ndarray
    distance: np.ndarray
    body_b: np.ndarray

    def __len__(self) -> int:
        return len(self.distance)


class World:
    """One pybullet world: a ground plane at z = 0, gravity along -z, a fixed time step.

    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, params: SimParams | None = None) -> None:
        self.params = params or SimParams()
        with quiet(fds=(1,)):  # some of pybullet's C code prints when it connects
            self._client = BulletClient(connection_mode=pybullet.DIRECT)
        self._closed = False
        self._populate()

    def _populate(self) -> None:
        """Set the engine parameters and create the ground: the state of a new world."""
        self._load_flags = pybullet.URDF_USE_INERTIA_FROM_FILE
        if self.params.polyhedral_contacts:
            self._load_flags |= pybullet.URDF_INITIALIZE_SAT_FEATURES
        c = self._client
        c.setGravity(0.0, 0.0, -self.params.gravity_m_s2)
        c.setTimeStep(self.params.time_step_s)
        c.setPhysicsEngineParameter(numSolverIterations=self.params.solver_iterations)
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        self.ground_uid = c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane)
        c.changeDynamics(
            self.ground_uid,
            -1,
            lateralFriction=self.params.ground_friction,
            restitution=self.params.ground_restitution,
        )
        self._bodies: dict[int, Body] = {}
        self._static: set[int] = set()
        self._vertices: dict[int, np.ndarray] = {}

    def reset(self) -> None:
        """Empty the world: as new (the engine is rebuilt), but without reconnecting.

        Every body is removed and every saved state is dropped; a world after ``reset()``
        evolves exactly as a freshly constructed one, and costs far less than a new client.
        """
        self.client.resetSimulation()
        self._populate()

    # -- lifetime -------------------------------------------------------------------------
    @property
    def client(self) -> BulletClient:
        """The raw client, for the physics package's own modules (camera, contacts)."""
        if self._closed:
            raise PhysicsError("the physics world is closed")
        return self._client

    def close(self) -> None:
        if not self._closed:
            with contextlib.suppress(Exception):
                self._client.disconnect()
            self._closed = True

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        with contextlib.suppress(Exception):
            self.close()

    # -- bodies ---------------------------------------------------------------------------
    @property
    def bodies(self) -> tuple[Body, ...]:
        return tuple(self._bodies.values())

    def add(
        self, obj: ObjectDef, *, definition: Definition = "convex", pose: Pose | None = None
    ) -> Body:
        """Load ``obj`` with its ``"convex"`` or ``"full"`` definition at ``pose`` (at rest)."""
        pose = pose or Pose.identity()
        path = obj.urdf(definition)
        try:
            uid = self.client.loadURDF(
                str(path),
                basePosition=pose.position.tolist(),
                baseOrientation=pose.quaternion_xyzw.tolist(),
                flags=self._load_flags,
            )
        except pybullet.error as exc:
            raise PhysicsError(f"{path}: pybullet cannot load this URDF ({exc})") from None
        self.client.changeDynamics(
            uid,
            -1,
            lateralFriction=obj.friction,
            restitution=obj.restitution,
            collisionMargin=self.params.collision_margin_m,
        )
        body = Body(uid=uid, obj=obj, definition=definition)
        self._bodies[uid] = body
        return body

    def remove(self, body: Body) -> None:
        self.client.removeBody(body.uid)
        self._bodies.pop(body.uid, None)
        self._static.discard(body.uid)
        self._vertices.pop(body.uid, None)

    def set_static(self, body: Body, static: bool) -> None:
        """Freeze a body (mass 0: unmoved by gravity and contacts) or release it."""
        if static:
            self.client.changeDynamics(body.uid, -1, mass=0.0)
            self.client.resetBaseVelocity(body.uid, [0, 0, 0], [0, 0, 0])
            self._static.add(body.uid)
        else:
            self.client.changeDynamics(
                body.uid,
                -1,
                mass=body.obj.mass_kg,
                localInertiaDiagonal=body.obj.inertia_diagonal_kg_m2.tolist(),
            )
            self._static.discard(body.uid)

    def is_static(self, body: Body) -> bool:
        return body.uid in self._static

    # -- state ----------------------------------------------------------------------------
    def pose(self, body: Body) -> Pose:
        position, quaternion = self.client.getBasePositionAndOrientation(body.uid)
        return Pose(np.array(position), np.array(quaternion))

    def set_pose(self, body: Body, pose: Pose, *, zero_velocity: bool = True) -> None:
        self.client.resetBasePositionAndOrientation(
            body.uid, pose.position.tolist(), pose.quaternion_xyzw.tolist()
        )
        if zero_velocity:
            self.client.resetBaseVelocity(body.uid, [0, 0, 0], [0, 0, 0])

    def velocity(self, body: Body) -> tuple[np.ndarray, np.ndarray]:
        """Linear (m/s) and angular (rad/s) velocity of the body's centre of mass, world frame."""
        linear, angular = self.client.getBaseVelocity(body.uid)
        return np.array(linear), np.array(angular)

    def kinetic_energy(self, body: Body) -> float:
        """Translational plus rotational kinetic energy in joules (0 for a frozen body)."""
        if body.uid in self._static:
            return 0.0
        linear, angular = self.velocity(body)
        rotation = self.pose(body).rotation.as_matrix()
        omega_body = rotation.T @ angular
        rotational = 0.5 * float(omega_body @ (body.obj.inertia_diagonal_kg_m2 * omega_body))
        return 0.5 * body.obj.mass_kg * float(linear @ linear) + rotational

    def collision_vertices(self, body: Body) -> np.ndarray:
        """(n, 3) float: vertices of the body's convex collision shapes, object frame.

        These are the corners of what the engine collides (each convex part's hull), read once
        from the engine and cached for the body's lifetime.
        """
        vertices = self._vertices.get(body.uid)
        if vertices is None:
            count, points = self.client.getMeshData(body.uid, -1)
            if count <= 0:
                raise PhysicsError(f"{body.obj.urdf(body.definition)}: no collision vertices")
            vertices = np.asarray(points, dtype=float).reshape(-1, 3)
            vertices.setflags(write=False)
            self._vertices[body.uid] = vertices
        return vertices

    def aabb(self, body: Body, pose: Pose | None = None) -> np.ndarray:
        """(2, 3) float: exact world axis-aligned bounding box of the body's collision shapes.

        At the body's current pose, or at ``pose`` if given (the body is not moved). Computed
        from the hull vertices, not from the engine's broad-phase box, which is inflated by
        the collision margin and the contact threshold and loose for rotated shapes.
        """
        pose = pose or self.pose(body)
        points = pose.transform_points(self.collision_vertices(body))
        return np.array([points.min(axis=0), points.max(axis=0)])

    def step(self, n: int = 1) -> None:
        step = self.client.stepSimulation
        for _ in range(n):
            step()

    def contacts(self, a: Body, b: Body | int | None = None) -> Contacts:
        """Contact points of ``a`` with ``b`` (or with anything), from the last step.

        ``b`` may be a body or a raw uid such as :attr:`ground_uid`.
        """
        if b is None:
            points = self.client.getContactPoints(bodyA=a.uid)
        else:
            uid = b if isinstance(b, int) else b.uid
            points = self.client.getContactPoints(bodyA=a.uid, bodyB=uid)
        return contacts_from_points(points)

    def count_contacts(self, a: Body, b: Body | int | None = None) -> int:
        """Number of contact points of ``a`` with ``b`` (or anything), without building arrays."""
        if b is None:
            return len(self.client.getContactPoints(bodyA=a.uid))
        uid = b if isinstance(b, int) else b.uid
        return len(self.client.getContactPoints(bodyA=a.uid, bodyB=uid))

    def closest_distance(self, a: Body, b: Body, max_distance: float = 0.05) -> float:
        """Smallest signed distance between two bodies (``max_distance`` if farther)."""
        points = self.client.getClosestPoints(a.uid, b.uid, max_distance)
        if not points:
            return max_distance
        return float(min(p[8] for p in points))

    def save_state(self) -> int:
        """Save the whole dynamic state in memory; returns an id for :meth:`restore_state`."""
        return self.client.saveState()

    def restore_state(self, state_id: int) -> None:
        self.client.restoreState(stateId=state_id)

    def remove_state(self, state_id: int) -> None:
        self.client.removeState(state_id)

    @contextlib.contextmanager
    def snapshot(self) -> Iterator[None]:
        """Run a block and undo every pose and velocity change it made (try-then-undo search).

        Frozen/released flags set inside the block are undone too.
        """
        static_before = set(self._static)
        state = self.save_state()
        try:
            yield
        finally:
            for uid, body in self._bodies.items():
                if (uid in static_before) != (uid in self._static):
                    self.set_static(body, uid in static_before)
            self.restore_state(state)
            self.remove_state(state)

    @contextlib.contextmanager
    def checkpoint(self) -> Iterator[Callable[[], None]]:
        """Save the state once; the block gets ``restore()``, to go back to it any number of times.

        Restores what :meth:`snapshot` restores (poses, velocities, frozen flags), and leaves
        the world restored at the end of the block. A try-then-undo loop that always undoes
        to the same state saves once instead of once per try (``saveState`` serialises every
        body and costs milliseconds; ``restoreState`` costs microseconds).
        """
        static_before = set(self._static)
        state = self.save_state()

        def restore() -> None:
            for uid, body in self._bodies.items():
                if (uid in static_before) != (uid in self._static):
                    self.set_static(body, uid in static_before)
            self.restore_state(state)

        try:
            yield restore
        finally:
            restore()
            self.remove_state(state)


def contacts_from_points(points: tuple) -> Contacts:
    """Convert pybullet's ``getContactPoints`` tuples to a :class:`Contacts` of arrays."""
    if not points:
        empty3 = np.zeros((0, 3))
        return Contacts(empty3, empty3.copy(), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int))
    return Contacts(
        position_on_b=np.array([p[6] for p in points], dtype=float),
        normal_on_b=np.array([p[7] for p in points], dtype=float),
        normal_force=np.array([p[9] for p in points], dtype=float),
        distance=np.array([p[8] for p in points], dtype=float),
        body_b=np.array([p[2] for p in points], dtype=int),
    )
