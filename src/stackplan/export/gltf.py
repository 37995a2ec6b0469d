"""The planned tower as a glTF 2.0 binary scene (``.glb``) that any 3D viewer opens.

One node per object, named by the object's id, holding the object's full surface mesh (in its
object frame) and the planned pose as the node's transform. glTF is y-up by convention while
stackplan's world is z-up, so by default the nodes hang under a root node ``world`` that turns
z-up into y-up (a rotation of -90 degrees about x); ``up="z"`` leaves the world frame as is.
The plan's planner, seed, objects and poses are written into the scene's ``extras``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import GeometryError, ParameterError
from stackplan.fileio import atomic_write_bytes
from stackplan.planfile import Plan
from stackplan.render import color_of
from stackplan.text import plural

ROOT_NODE = "world"

#: (4, 4) float: glTF's y-up frame from stackplan's z-up world frame.
Y_UP_FROM_Z_UP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def tower_scene(
    plan: Plan, objects: Sequence[ObjectDef], *, up: Literal["y", "z"] = "y"
) -> trimesh.Scene:
    """A scene of the tower: node ``<object id>`` per placement, under the root ``world``.

    Parameters
    ----------
    plan : Plan
    objects : sequence of ObjectDef
        Each placement's definition, in plan order.
    up : {"y", "z"}
        "y" turns the world so that glTF viewers show the tower upright.
    """
    if up not in ("y", "z"):
        raise ParameterError(f"up must be 'y' or 'z', got {up!r}")
    if len(objects) != plan.count:
        steps, given = plural(plan.count, "step"), plural(len(objects), "object")
        raise ParameterError(f"the plan has {steps} but {given} given")
    scene = trimesh.Scene(base_frame=ROOT_NODE)
    root = Y_UP_FROM_Z_UP if up == "y" else np.eye(4)
    scene.graph.update(frame_from=ROOT_NODE, frame_to=f"{ROOT_NODE}:{up}-up", matrix=root)
    parent = f"{ROOT_NODE}:{up}-up"
    for index, (placement, obj) in enumerate(zip(plan.placements, objects, strict=True)):
        try:
            mesh = obj.load_mesh()
        except Exception as exc:
            raise GeometryError(f"{obj.mesh_path}: cannot read the object's mesh ({exc})") from None
        mesh.visual = trimesh.visual.ColorVisuals(
            mesh, face_colors=(np.array(color_of(index)) * 255).astype(np.uint8)
        )
        scene.add_geometry(
            mesh,
            node_name=obj.id,
            geom_name=obj.id,
            parent_node_name=parent,
            transform=placement.pose.matrix(),
            metadata={"step": index, "object": obj.id},
        )
    scene.metadata.update(scene_metadata(plan, up=up))
    return scene


def scene_metadata(plan: Plan, *, up: str) -> dict[str, Any]:
    """What the scene's ``extras`` record (JSON-serialisable)."""
    return {
        "generator": "stackplan",
        "up_axis": up,
        "units": "metres",
        "planner": plan.planner,
        "seed": plan.seed,
        "count": plan.count,
        "height_m": plan.height_m,
        "manifest_sha256": plan.manifest_sha256,
        "steps": [{"object": p.object_id, **p.pose.to_dict()} for p in plan.placements],
    }


def glb_bytes(scene: trimesh.Scene) -> bytes:
    """Encode a scene as binary glTF."""
    return trimesh.exchange.gltf.export_glb(scene)


def export_tower(
    plan: Plan,
    objects: Sequence[ObjectDef],
    path: str | Path,
    *,
    up: Literal["y", "z"] = "y",
) -> Path:
    """Write the tower as a ``.glb`` at ``path`` atomically."""
    return atomic_write_bytes(path, glb_bytes(tower_scene(plan, objects, up=up)))
