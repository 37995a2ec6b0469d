"""A tower built in MuJoCo the way :mod:`stackplan.physics.build` builds it in pybullet.

A second engine as a cross-check of the judge: the scene is the exported MJCF
(:func:`stackplan.export.mjcf.mjcf_text`: convex parts as mesh geoms, masses and inertias of
``object.json``, friction as planned, the ground), and the build follows pybullet's step for
step: the objects are placed one at a time at their targets (the planned pose moved by the
placement error in a noisy build), each released at rest and left to settle for
``settle_s``, then the tower is held for ``hold_s``. Every object is judged by the same rules
and thresholds (:func:`stackplan.physics.build.classify` on the largest deviations seen at any
checkpoint, the net speed over the last :data:`~stackplan.physics.build.SPEED_WINDOW_S`, "off
tower" when an object above the first touches the ground, "inside" when a nominal release had
to be pushed out of the tower farther than ``displacement_mm``).

All objects are in the model from the start (one compile); an object not yet placed is parked
far from the tower, its gravity compensated, so it neither falls nor touches anything until
its turn. A release that penetrates the tower deeper than ``penetration_mm`` is pushed the
least way out, as pybullet's build does, along the normal of its deepest contact.

``mujoco`` is an optional dependency (``pip install stackplan[mujoco]``), imported when a build
starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError, PhysicsError
from stackplan.export.mjcf import GROUND_NAME, MujocoParams, mjcf_text, quaternion_wxyz
from stackplan.physics.build import (
    SPEED_WINDOW_S,
    BuildParams,
    BuildResult,
    MeasuredBuild,
    run_build,
)
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planfile import Placement

#: Where the objects not yet placed wait: this far along x, a metre apart, well above ground.
PARK_X_M = 1000.0
PARK_Z_M = 100.0


def import_mujoco() -> Any:
    """The ``mujoco`` module, or a one-line error saying how to install it."""
    try:
        import mujoco
    except ImportError as exc:
        raise ParameterError(
            f"the MuJoCo engine needs the mujoco package: pip install 'stackplan[mujoco]' ({exc})"
        ) from None
    return mujoco


def load_model(xml: str, *, gravcomp_bodies: Sequence[str] = ()) -> Any:
    """Compile an MJCF text, the bodies named in ``gravcomp_bodies`` compiled with their
    gravity compensated (MuJoCo applies compensation only to bodies that had it when the model
    was compiled, so it can be switched off later but not on); a :class:`PhysicsError` naming
    MuJoCo's complaint if the text does not compile."""
    mujoco = import_mujoco()
    try:
        spec = mujoco.MjSpec.from_string(xml)
        for name in gravcomp_bodies:
            spec.body(name).gravcomp = 1.0
        return spec.compile()
    except ValueError as exc:
        raise PhysicsError(f"MuJoCo cannot compile the tower's scene ({exc})") from None


class MujocoTowerBuild(MeasuredBuild):
    """A tower built in one MuJoCo model: :meth:`place` each object, then :meth:`hold`.

    The model (``MjModel``, fixed) is compiled once for the whole plan; the state (``MjData``)
    changes as objects are placed, in the order of ``objects``. The release, the checkpoints
    and the verdicts are :class:`~stackplan.physics.build.MeasuredBuild`'s, as pybullet's
    :class:`~stackplan.physics.build.TowerBuild`'s, without its planner-only parts (rest exit,
    mark and rewind).
    """

    def __init__(
        self,
        objects: Sequence[ObjectDef],
        params: BuildParams,
        simulation: SimParams,
        mujoco_params: MujocoParams,
        *,
        nominal: bool = True,
    ) -> None:
        super().__init__(params, nominal=nominal, time_step_s=mujoco_params.timestep_s)
        self.mujoco = import_mujoco()
        self.objects = list(objects)
        self.simulation, self.mujoco_params = simulation, mujoco_params
        poses = [
            Pose([PARK_X_M + i, 0.0, PARK_Z_M], [0.0, 0.0, 0.0, 1.0])
            for i in range(len(self.objects))
        ]
        xml = mjcf_text(
            self.objects,
            poses,
            simulation=simulation,
            params=mujoco_params,
            definition=params.definition,
        )
        self.model = load_model(xml, gravcomp_bodies=[o.id for o in self.objects])
        self.data = self.mujoco.MjData(self.model)
        m = self.model
        self.body_ids = [
            self.mujoco.mj_name2id(m, self.mujoco.mjtObj.mjOBJ_BODY, o.id) for o in self.objects
        ]
        self.ground_geom = self.mujoco.mj_name2id(m, self.mujoco.mjtObj.mjOBJ_GEOM, GROUND_NAME)
        self.qpos_address = [int(m.jnt_qposadr[m.body_jntadr[b]]) for b in self.body_ids]
        self.qvel_address = [int(m.jnt_dofadr[m.body_jntadr[b]]) for b in self.body_ids]
        # parked objects float until placed; the top of each from its hull's vertices
        self.hulls = [o.load_mesh().convex_hull.vertices for o in self.objects]
        self.mujoco.mj_forward(m, self.data)

    # -- state ----------------------------------------------------------------------------
    def pose(self, i: int) -> Pose:
        q = self.data.qpos[self.qpos_address[i] : self.qpos_address[i] + 7]
        return Pose(q[:3].copy(), [q[4], q[5], q[6], q[3]])

    def poses(self) -> tuple[Pose, ...]:
        return tuple(self.pose(i) for i in range(len(self)))

    def set_pose(self, i: int, pose: Pose) -> None:
        a = self.qpos_address[i]
        self.data.qpos[a : a + 3] = pose.position
        self.data.qpos[a + 3 : a + 7] = quaternion_wxyz(pose)
        v = self.qvel_address[i]
        self.data.qvel[v : v + 6] = 0.0
        self.mujoco.mj_forward(self.model, self.data)

    def contacts_of(self, i: int) -> list[tuple[float, np.ndarray, int]]:
        """Contacts of object ``i`` now: (signed distance m beyond the contact's rest gap, so
        negative is a penetration; unit normal pointing away from the other geom towards
        object ``i``; the other body id)."""
        m, d = self.model, self.data
        body = self.body_ids[i]
        found = []
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            normal = np.array(c.frame[:3])  # from geom1 towards geom2
            dist = float(c.dist - c.includemargin)
            if b1 == body:
                found.append((dist, -normal, b2))
            elif b2 == body:
                found.append((dist, normal, b1))
        return found

    def _touches_ground(self, index: int) -> bool:
        return any(other == 0 for _, _, other in self.contacts_of(index))

    def push_clear(self, i: int, *, tolerance_m: float, max_move_m: float = 0.1) -> float:
        """Move object ``i`` out of what it penetrates deeper than ``tolerance_m`` along the
        normal of its deepest contact, round after round; the distance moved, metres."""
        start = self.pose(i).position
        for _ in range(50):
            contacts = self.contacts_of(i)
            if not contacts:
                break
            dist, normal, _ = min(contacts, key=lambda c: c[0])
            moved = float(np.linalg.norm(self.pose(i).position - start))
            if -dist <= tolerance_m or moved >= max_move_m:
                break
            self.set_pose(i, self.pose(i).translated((-dist + 0.5 * tolerance_m) * normal))
        return float(np.linalg.norm(self.pose(i).position - start))

    # -- the build ------------------------------------------------------------------------
    def step(self, steps: int) -> None:
        for _ in range(steps):
            self.mujoco.mj_step(self.model, self.data)
        if not np.all(np.isfinite(self.data.qpos)):
            raise PhysicsError("the MuJoCo simulation diverged (non-finite state)")

    def settle(self, steps: int) -> None:
        window = max(1, round(SPEED_WINDOW_S / self.mujoco_params.timestep_s))
        lead = max(0, steps - window)
        self.step(lead)
        self.speed_window = (self.poses(), (steps - lead) * self.mujoco_params.timestep_s)
        self.step(steps - lead)

    def _release(self, obj: ObjectDef, target: Pose) -> float:
        i = len(self)
        if i >= len(self.objects) or obj.id != self.objects[i].id:
            expected = self.objects[i].id if i < len(self.objects) else "none"
            raise ParameterError(f"placed {obj.id!r}, but the build's next object is {expected}")
        self.model.body_gravcomp[self.body_ids[i]] = 0.0
        self.set_pose(i, target)
        return self.push_clear(i, tolerance_m=self.params.penetration_mm / 1000.0)

    def _objects(self) -> list[ObjectDef]:
        return self.objects[: len(self)]

    def _height(self) -> float:
        """Highest point of the objects placed (of their full meshes' convex hulls)."""
        return max(
            (
                float(self.pose(i).transform_points(self.hulls[i])[:, 2].max())
                for i in range(len(self))
            ),
            default=0.0,
        )


def build_tower_mujoco(
    placements: Sequence[Placement],
    objects: Sequence[ObjectDef],
    params: BuildParams,
    simulation: SimParams,
    *,
    mujoco_params: MujocoParams | None = None,
    errors: Sequence[tuple[np.ndarray, Rotation]] | None = None,
    stop_on_failure: bool = False,
) -> BuildResult:
    """Build the plan's tower in MuJoCo and measure it, as
    :func:`stackplan.physics.build.build_tower` does in pybullet (same arguments, same result).
    """
    build = MujocoTowerBuild(
        objects, params, simulation, mujoco_params or MujocoParams(), nominal=errors is None
    )
    return run_build(build, placements, objects, errors, stop_on_failure=stop_on_failure)
