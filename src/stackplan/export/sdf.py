"""The planned tower as an SDF world (one file, meshes referenced) and a URDF per object.

``world.sdf`` holds a static ground plane and one model per object, named by its id, posed at
its target (``<pose>x y z roll pitch yaw</pose>``: extrinsic x-y-z Euler angles, radians, of
the object frame: origin at the centre of mass, axes along the principal axes of inertia). Each
model's link has the mass and principal moments of ``object.json`` at the link origin, the
object's convex parts as collision meshes, its full mesh as the visual, and its friction as
``<surface><friction><ode><mu>``. Mesh files are referenced relative to the world file.

pybullet loads the world with ``loadSDF``: it reads the poses, the masses and the meshes, but
computes the inertia from the collision shapes and leaves friction at its default, and it has
no flag to read them from the file. For an exact pybullet scene load the per-object URDFs
(``urdf/<id>.urdf``, the same meshes, inertia and friction in the file) with
``loadURDF(path, position, quaternion_xyzw, flags=URDF_USE_INERTIA_FROM_FILE)`` at the world's
poses (or the pick-and-place file's).

Nothing here touches the disk: the functions build text; the caller says how a mesh file is
referenced.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import escape, quoteattr

from stackplan.assets.objectdef import ObjectDef
from stackplan.assets.urdf import urdf_text
from stackplan.errors import ParameterError
from stackplan.export.mjcf import MeshReference, absolute_reference, part_paths
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams


def _vec(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _mesh(uri: str) -> str:
    return f"<geometry><mesh><uri>{escape(uri)}</uri></mesh></geometry>"


def _inertia(diagonal: Sequence[float]) -> str:
    """An ``<inertia>`` of principal moments (the link frame is the principal frame)."""
    ixx, iyy, izz = (f"{float(v):.12g}" for v in diagonal)
    return (
        f"<inertia><ixx>{ixx}</ixx><ixy>0</ixy><ixz>0</ixz><iyy>{iyy}</iyy><iyz>0</iyz>"
        f"<izz>{izz}</izz></inertia>"
    )


def _surface(friction: float, restitution: float) -> str:
    return (
        f"<surface><friction><ode><mu>{friction:.9g}</mu><mu2>{friction:.9g}</mu2></ode>"
        f"</friction><bounce><restitution_coefficient>{restitution:.9g}"
        "</restitution_coefficient></bounce></surface>"
    )


def sdf_world_text(
    objects: Sequence[ObjectDef],
    poses: Sequence[Pose],
    *,
    simulation: SimParams,
    definition: str = "full",
    mesh_reference: MeshReference = absolute_reference,
    world_name: str = "stackplan_tower",
) -> str:
    """The SDF 1.6 world of the tower: ``objects[i]`` at ``poses[i]`` on a ground plane."""
    if len(objects) != len(poses):
        raise ParameterError(f"{len(objects)} objects but {len(poses)} poses given")
    models = []
    for obj, pose in zip(objects, poses, strict=True):
        inertia = obj.inertia_diagonal_kg_m2
        surface = _surface(obj.friction, obj.restitution)
        collisions = "\n".join(
            f"        <collision name={quoteattr(f'part_{k:03d}')}>"
            f"{_mesh(mesh_reference(obj, path))}{surface}</collision>"
            for k, path in enumerate(part_paths(obj, definition))
        )
        models.append(
            f"""    <model name={quoteattr(obj.id)}>
      <pose>{_vec([*pose.position, *pose.euler_xyz])}</pose>
      <link name={quoteattr(obj.id)}>
        <inertial>
          <pose>0 0 0 0 0 0</pose>
          <mass>{obj.mass_kg:.12g}</mass>
          {_inertia(inertia)}
        </inertial>
{collisions}
        <visual name="visual">{_mesh(mesh_reference(obj, obj.mesh_path))}</visual>
      </link>
    </model>"""
        )
    ground = _surface(simulation.ground_friction, simulation.ground_restitution)
    # pybullet's SDF reader needs an <inertial> on a static link too (it crashes without one)
    return f"""<?xml version="1.0"?>
<sdf version="1.6">
  <world name={quoteattr(world_name)}>
    <gravity>0 0 {-simulation.gravity_m_s2:.9g}</gravity>
    <model name="ground">
      <static>true</static>
      <pose>0 0 0 0 0 0</pose>
      <link name="ground">
        <inertial><mass>0</mass>{_inertia([0.0, 0.0, 0.0])}</inertial>
        <collision name="plane">
          <geometry><plane><normal>0 0 1</normal><size>100 100</size></plane></geometry>
          {ground}
        </collision>
      </link>
    </model>
{chr(10).join(models)}
  </world>
</sdf>
"""


def object_urdf_text(
    obj: ObjectDef, *, definition: str = "full", mesh_reference: MeshReference = absolute_reference
) -> str:
    """The URDF of one object (link frame = object frame), meshes referenced as given."""
    return urdf_text(
        obj.id,
        mass_kg=obj.mass_kg,
        inertia_diagonal_kg_m2=obj.inertia_diagonal_kg_m2,
        visual_mesh=mesh_reference(obj, obj.mesh_path),
        collision_meshes=[mesh_reference(obj, p) for p in part_paths(obj, definition)],
        friction=obj.friction,
        restitution=obj.restitution,
    )
