"""Pure builders of URDF text. Nothing here touches the disk."""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np


def _vec(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def urdf_text(
    name: str,
    *,
    mass_kg: float,
    inertia_diagonal_kg_m2: Sequence[float],
    visual_mesh: str,
    collision_meshes: Sequence[str],
    friction: float,
    restitution: float,
) -> str:
    """URDF of one rigid link whose inertial frame is its link frame.

    Parameters
    ----------
    name : str
        Robot and link name.
    mass_kg : float
        Mass in kilograms.
    inertia_diagonal_kg_m2 : (3,) float
        Principal moments of inertia about the centre of mass (the link frame's axes).
    visual_mesh : str
        Path of the visual mesh, relative to the URDF file.
    collision_meshes : sequence of str
        One convex mesh file per collision element, relative to the URDF file.
    friction, restitution : float
        Lateral friction coefficient and restitution written into the ``<contact>`` block.
    """
    inertia = np.asarray(inertia_diagonal_kg_m2, dtype=float)
    if inertia.shape != (3,):
        raise ValueError(f"inertia diagonal must have shape (3,), got {inertia.shape}")
    collisions = "\n".join(
        f"""    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename={quoteattr(mesh)} scale="1 1 1"/></geometry>
    </collision>"""
        for mesh in collision_meshes
    )
    return f"""<?xml version="1.0"?>
<robot name={quoteattr(name)}>
  <link name={quoteattr(name)}>
    <contact>
      <lateral_friction value="{friction:.9g}"/>
      <restitution value="{restitution:.9g}"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{mass_kg:.9g}"/>
      <inertia ixx="{inertia[0]:.9g}" ixy="0" ixz="0"
               iyy="{inertia[1]:.9g}" iyz="0" izz="{inertia[2]:.9g}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename={quoteattr(visual_mesh)} scale="1 1 1"/></geometry>
      <material name="stone"><color rgba="0.62 0.58 0.52 1"/></material>
    </visual>
{collisions}
  </link>
</robot>
"""
