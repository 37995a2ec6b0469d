"""The planned tower as an MJCF scene for MuJoCo.

One body per object, named by its id, with a free joint, at its target pose (the plan's pose:
origin at the object's centre of mass, axes along its principal axes of inertia). The body's
``<inertial>`` is the mass and principal moments of ``object.json`` at the body origin
(``diaginertia``: the object frame is the principal frame). Its collision geoms are the
object's convex parts (the ``fine`` parts of the precise ``full`` definition, or the coarse
``convex`` ones), one mesh geom each; MuJoCo collides a mesh as its convex hull, which for a
convex part is the part itself. The ground is a plane at z = 0, gravity is along -z.

Friction as planned: pybullet multiplies the two bodies' coefficients at a contact (0.8 on
0.8 grips like 0.64), MuJoCo takes the larger of the two. The ground touches each geom through
a ``<contact><pair>`` of its own whose friction is the product of the ground's coefficient
(the plan's ``simulation.ground_friction``) and the object's. When every object has the same
coefficient ``f`` the object geoms get ``f * f``, which is then what two objects grip with;
when the objects' coefficients differ every pair of geoms of two objects is listed as a pair
too, with the product of its two coefficients, and the default collision filter is off.

Objects of several parts rest a little apart, as in pybullet (see
:attr:`MujocoParams.compound_gap_m`).

Nothing here touches the disk: :func:`mjcf_text` builds the text; the caller says how a mesh
file is referenced (an absolute path for a scene loaded in place, a relative one for an
exported folder).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import InputFileError, ParameterError
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams

GROUND_NAME = "ground"

#: How a mesh file is written into the scene: (object, part path on disk) -> file attribute.
MeshReference = Callable[[ObjectDef, Path], str]


@dataclass(frozen=True)
class MujocoParams:
    """MuJoCo's solver and contact settings of an exported scene and of the MuJoCo judge.

    Attributes
    ----------
    timestep_s : float
        Fixed simulation step (MuJoCo's default 0.002 s).
    integrator : {"implicitfast", "Euler", "implicit", "RK4"}
    cone : {"elliptic", "pyramidal"}
        Friction cone. The elliptic cone is the exact Coulomb cone; the pyramidal one
        approximates it by its edges, as pybullet's two friction directions do.
    impratio : float
        Ratio of frictional to normal constraint impedance; above 1 makes friction harder
        (less creep on a slope) with the elliptic cone.
    condim : {3, 4, 6}
        Contact dimensions: 3 is sliding friction only (pybullet's default: no torsional or
        rolling friction), 4 adds torsional friction, 6 rolling friction too.
    torsional_friction, rolling_friction : float
        The second and third friction coefficients (used with condim 4 and 6), metres.
    solref_timeconst_s, solref_dampratio : float
        Contact stiffness as a mass-spring-damper: time constant and damping ratio. Smaller is
        stiffer (less sinking in); keep it at least twice the time step. 0.004 s, stiffer than
        MuJoCo's default 0.02 s, rests the stones as pybullet's hard contacts do (with the
        default, a stone of a 3-stone tower of real stones turns 8 degrees as it settles, under
        1 degree with 0.004 s).
    solimp_dmin, solimp_dmax, solimp_width_m : float
        Contact impedance (MuJoCo's ``solimp``; its defaults are 0.9, 0.95, 1 mm): how much of
        the constraint is enforced, rising from ``dmin`` at first touch to ``dmax`` at
        ``width`` of penetration. Closer to 1 is harder (a resting stone sinks in less).
    iterations : int
        Main solver iterations per step.
    noslip_iterations : int
        Iterations of the no-slip post-solver (0 off), which removes the slow creep that soft
        contacts allow under friction.
    compound_gap_m : float
        The gap an object of several convex parts keeps at rest to what it touches, as in
        pybullet: pybullet keeps the default 1 mm collision margin on each part of a
        compound shape (``SimParams.collision_margin_m`` reaches only single-shape bodies),
        so a stone rests 1 mm above the ground and 2 mm above another stone, and plans are
        made that way. MuJoCo's meshes touch exactly; this ``margin`` of the object geoms and
        their ground pairs (MuJoCo, as Bullet, adds the margins of two geoms) makes them rest
        as in pybullet. 0 lets the meshes touch; objects of one part (boxes) always touch.
    multiccd : bool
        Several contact points per pair of convex meshes (MuJoCo otherwise makes one a step,
        so a box on a box balances on one point at a time).
    """

    timestep_s: float = field(default=0.002, metadata={"help": "simulation step, s"})
    integrator: Literal["implicitfast", "Euler", "implicit", "RK4"] = field(
        default="implicitfast", metadata={"help": "numerical integrator"}
    )
    cone: Literal["elliptic", "pyramidal"] = field(
        default="elliptic", metadata={"help": "friction cone"}
    )
    impratio: float = field(default=1.0, metadata={"help": "frictional to normal impedance ratio"})
    condim: int = field(
        default=3, metadata={"help": "contact dimensions: 3 sliding, 4 +torsional, 6 +rolling"}
    )
    torsional_friction: float = field(
        default=0.0, metadata={"help": "torsional friction (condim >= 4), m"}
    )
    rolling_friction: float = field(
        default=0.0, metadata={"help": "rolling friction (condim 6), m"}
    )
    solref_timeconst_s: float = field(
        default=0.004, metadata={"help": "contact time constant, s (smaller: stiffer)"}
    )
    solref_dampratio: float = field(default=1.0, metadata={"help": "contact damping ratio"})
    solimp_dmin: float = field(
        default=0.99, metadata={"help": "contact impedance at zero penetration (0..1)"}
    )
    solimp_dmax: float = field(
        default=0.999, metadata={"help": "contact impedance at solimp width (0..1)"}
    )
    solimp_width_m: float = field(
        default=0.001, metadata={"help": "penetration over which impedance goes dmin -> dmax, m"}
    )
    iterations: int = field(default=100, metadata={"help": "solver iterations per step"})
    noslip_iterations: int = field(
        default=0, metadata={"help": "no-slip solver iterations (0: off)"}
    )
    compound_gap_m: float = field(
        default=0.001,
        metadata={"help": "rest gap of a multi-part object to what it touches, m (pybullet's)"},
    )
    multiccd: bool = field(
        default=True, metadata={"help": "several contact points per pair of convex meshes"}
    )

    def __post_init__(self) -> None:
        paramcheck.numbers(self, ("timestep_s",), maximum=0.1, strict=True)
        paramcheck.numbers(self, ("solref_timeconst_s", "solref_dampratio"), strict=True)
        paramcheck.numbers(self, ("impratio", "solimp_width_m"), strict=True)
        paramcheck.numbers(self, ("solimp_dmin", "solimp_dmax"), maximum=0.9999)
        paramcheck.numbers(self, ("torsional_friction", "rolling_friction"))
        paramcheck.numbers(self, ("compound_gap_m",), maximum=0.01)
        paramcheck.one_of(self, "integrator", ("implicitfast", "Euler", "implicit", "RK4"))
        paramcheck.one_of(self, "cone", ("elliptic", "pyramidal"))
        if self.condim not in (3, 4, 6) or isinstance(self.condim, bool):
            raise ParameterError(f"condim must be 3, 4 or 6, got {self.condim!r}")
        paramcheck.integers(self, ("iterations",), minimum=1)
        paramcheck.integers(self, ("noslip_iterations",), minimum=0)
        paramcheck.flags(self, ("multiccd",))


def part_paths(obj: ObjectDef, definition: str) -> list[Path]:
    """The convex parts of ``obj``'s ``"full"`` (fine parts) or ``"convex"`` definition."""
    key = {"full": "fine_parts", "convex": "convex_parts"}.get(definition)
    if key is None:
        raise ParameterError(f"definition must be 'full' or 'convex', got {definition!r}")
    files = obj.metadata.get("files", {})
    parts = files.get(key) if isinstance(files, dict) else None
    if not isinstance(parts, list) or not parts:
        raise InputFileError(f"{obj.folder / 'object.json'}: lists no files.{key}")
    paths = [obj.folder / str(p) for p in parts]
    for path in paths:
        if not path.is_file():
            raise InputFileError(f"{obj.folder / 'object.json'}: part {path.name} does not exist")
    return paths


def absolute_reference(obj: ObjectDef, path: Path) -> str:
    """Reference a mesh by its absolute path (a scene loaded where the objects are)."""
    return str(path.resolve())


def _vec(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def quaternion_wxyz(pose: Pose) -> np.ndarray:
    """(4,) float: the pose's quaternion in MuJoCo's scalar-first order."""
    x, y, z, w = pose.quaternion_xyzw
    return np.array([w, x, y, z])


def uniform_friction(objects: Sequence[ObjectDef]) -> float | None:
    """The objects' common friction coefficient, or None when they differ."""
    values = {float(o.friction) for o in objects}
    return values.pop() if len(values) == 1 else None


def mjcf_text(
    objects: Sequence[ObjectDef],
    poses: Sequence[Pose],
    *,
    simulation: SimParams,
    params: MujocoParams | None = None,
    definition: Literal["full", "convex"] = "full",
    mesh_reference: MeshReference = absolute_reference,
    model_name: str = "stackplan_tower",
) -> str:
    """The MJCF text of the tower: ``objects[i]`` free at ``poses[i]``.

    Parameters
    ----------
    objects : sequence of ObjectDef
        In plan order (body names are the object ids, which must be unique).
    poses : sequence of Pose
        World pose of each object's frame (the plan's target poses).
    simulation : SimParams
        The plan's physics parameters: gravity and the ground's friction.
    params : MujocoParams, optional
    definition : {"full", "convex"}
        Which convex parts become the collision geoms.
    mesh_reference : callable
        How a part's file is written into the scene (absolute path by default).
    """
    params = params or MujocoParams()
    if len(objects) != len(poses):
        raise ParameterError(f"{len(objects)} objects but {len(poses)} poses given")
    ids = [o.id for o in objects]
    if len(set(ids)) != len(ids):
        raise ParameterError("an MJCF scene needs each object once; the plan repeats one")
    common = uniform_friction(objects)
    pairs = common is None
    solref = f"{params.solref_timeconst_s:.9g} {params.solref_dampratio:.9g}"
    solimp = _vec([params.solimp_dmin, params.solimp_dmax, params.solimp_width_m])
    contact_params = f'condim="{params.condim}" solref="{solref}" solimp="{solimp}"'

    def friction(value: float, *, pair: bool = False) -> str:
        values = [value, params.torsional_friction, params.rolling_friction]
        # a pair's friction has 5 values: two sliding, one torsional, two rolling
        return _vec([value, *values, params.rolling_friction] if pair else values)

    assets: list[str] = []
    bodies: list[str] = []
    geoms: list[tuple[str, ObjectDef, float]] = []  # (geom name, object, its rest gap)
    for obj, pose in zip(objects, poses, strict=True):
        lines = [
            f"    <body name={quoteattr(obj.id)} pos={quoteattr(_vec(pose.position))} "
            f"quat={quoteattr(_vec(quaternion_wxyz(pose)))}>",
            "      <freejoint/>",
            f'      <inertial pos="0 0 0" mass="{obj.mass_kg:.12g}" '
            f"diaginertia={quoteattr(_vec(obj.inertia_diagonal_kg_m2))}/>",
        ]
        parts = part_paths(obj, definition)
        gap = params.compound_gap_m if len(parts) > 1 else 0.0
        geom_friction = obj.friction * (common if common is not None else 1.0)
        attributes = ' contype="0" conaffinity="0"' if pairs else f' margin="{gap:.9g}"'
        for k, path in enumerate(parts):
            mesh = f"{obj.id}/part_{k:03d}"
            assets.append(
                f"    <mesh name={quoteattr(mesh)} file={quoteattr(mesh_reference(obj, path))} "
                'inertia="convex"/>'
            )
            lines.append(
                f'      <geom name={quoteattr(mesh)} type="mesh" mesh={quoteattr(mesh)} '
                f"friction={quoteattr(friction(geom_friction))}{attributes}/>"
            )
            geoms.append((mesh, obj, gap))
        lines.append("    </body>")
        bodies.extend(lines)

    # the ground touches every geom through a pair of its own: its friction the product, its
    # margin the object's rest gap alone
    contact = ["  <contact>"]
    ground = simulation.ground_friction
    for i, (a, obj_a, gap_a) in enumerate(geoms):
        contact.append(
            f"    <pair geom1={quoteattr(GROUND_NAME)} geom2={quoteattr(a)} {contact_params} "
            f'margin="{gap_a:.9g}" '
            f"friction={quoteattr(friction(ground * obj_a.friction, pair=True))}/>"
        )
        if not pairs:
            continue
        for b, obj_b, gap_b in geoms[i + 1 :]:
            if obj_a.id != obj_b.id:
                contact.append(
                    f"    <pair geom1={quoteattr(a)} geom2={quoteattr(b)} {contact_params} "
                    f'margin="{gap_a + gap_b:.9g}" '
                    f"friction={quoteattr(friction(obj_a.friction * obj_b.friction, pair=True))}/>"
                )
    contact.append("  </contact>")
    flags = '    <flag multiccd="enable"/>\n' if params.multiccd else ""
    return "\n".join(
        [
            '<?xml version="1.0"?>',
            f"<mujoco model={quoteattr(model_name)}>",
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
            f'  <option timestep="{params.timestep_s:.9g}" gravity="0 0 '
            f'{-simulation.gravity_m_s2:.9g}" integrator="{params.integrator}" '
            f'cone="{params.cone}" impratio="{params.impratio:.9g}" '
            f'iterations="{params.iterations}" noslip_iterations="{params.noslip_iterations}">',
            flags + "  </option>",
            "  <default>",
            f"    <geom {contact_params}/>",
            "  </default>",
            "  <asset>",
            *assets,
            "  </asset>",
            "  <worldbody>",
            f'    <geom name={quoteattr(GROUND_NAME)} type="plane" size="0 0 1" '
            'contype="0" conaffinity="0"/>',
            *bodies,
            "  </worldbody>",
            *contact,
            "</mujoco>",
            "",
        ]
    )
