"""Every export of a tower written to disk: one format to a file, or all of them to a folder.

A folder holds::

    tower.glb          glTF scene (stackplan.export.gltf)
    scene.xml          MJCF scene for MuJoCo (stackplan.export.mjcf)
    world.sdf          SDF world (stackplan.export.sdf)
    urdf/<id>.urdf     one URDF per object, for pybullet
    pickplace.json     pick-and-place sequence (stackplan.export.pickplace)
    meshes/<id>/...    the meshes the scenes reference: full.obj and the convex parts

An MJCF or SDF file written alone gets the ``meshes/`` folder (and the SDF its ``urdf/``) beside
it. Every file is written atomically; a folder appears whole or not at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.export.gltf import glb_bytes, tower_scene
from stackplan.export.mjcf import MeshReference, MujocoParams, mjcf_text, part_paths
from stackplan.export.pickplace import pickplace_sequence
from stackplan.export.sdf import object_urdf_text, sdf_world_text
from stackplan.fileio import (
    atomic_directory,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
)
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planfile import Plan

#: The formats, by the suffix of the file they are written to.
SUFFIXES = {".glb": "glb", ".xml": "mjcf", ".sdf": "sdf", ".json": "pickplace"}
FORMATS = tuple(SUFFIXES.values())
FOLDER_FILES = {
    "glb": "tower.glb",
    "mjcf": "scene.xml",
    "sdf": "world.sdf",
    "pickplace": "pickplace.json",
}
MESH_FOLDER = "meshes"


def relative_reference(prefix: str = MESH_FOLDER) -> MeshReference:
    """Reference a mesh as ``<prefix>/<object id>/<its path in the object folder>``."""

    def reference(obj: ObjectDef, path: Path) -> str:
        return f"{prefix}/{obj.id}/{path.relative_to(obj.folder).as_posix()}"

    return reference


def copy_meshes(objects: Sequence[ObjectDef], folder: Path, definition: str) -> None:
    """Copy each object's full mesh and convex parts to ``folder/<id>/`` (as referenced)."""
    for obj in objects:
        for path in (obj.mesh_path, *part_paths(obj, definition)):
            target = folder / obj.id / path.relative_to(obj.folder)
            atomic_write_bytes(target, path.read_bytes())


def write_format(
    fmt: str,
    path: Path,
    plan: Plan,
    objects: Sequence[ObjectDef],
    *,
    simulation: SimParams,
    up: Literal["y", "z"] = "y",
    definition: Literal["full", "convex"] = "full",
    base_in_world: Pose | None = None,
    clearance_m: float = 0.05,
    mujoco_params: MujocoParams | None = None,
) -> list[Path]:
    """Write the tower in format ``fmt`` to the file ``path`` (meshes beside it); the paths
    written (the main file first)."""
    if fmt not in FORMATS:
        raise ParameterError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if len(objects) != plan.count:
        raise ParameterError(f"the plan has {plan.count} steps but {len(objects)} objects given")
    poses = [p.pose for p in plan.placements]
    folder = path.parent
    if fmt == "glb":
        return [atomic_write_bytes(path, glb_bytes(tower_scene(plan, objects, up=up)))]
    if fmt == "pickplace":
        data = pickplace_sequence(
            plan, objects, base_in_world=base_in_world, clearance_m=clearance_m
        )
        return [atomic_write_json(path, data)]
    written: list[Path] = []
    if fmt == "mjcf":
        text = mjcf_text(
            objects,
            poses,
            simulation=simulation,
            params=mujoco_params,
            definition=definition,
            mesh_reference=relative_reference(),
        )
        written.append(atomic_write_text(path, text))
    else:
        text = sdf_world_text(
            objects,
            poses,
            simulation=simulation,
            definition=definition,
            mesh_reference=relative_reference(),
        )
        written.append(atomic_write_text(path, text))
        for obj in objects:
            urdf = object_urdf_text(
                obj, definition=definition, mesh_reference=relative_reference(f"../{MESH_FOLDER}")
            )
            written.append(atomic_write_text(folder / "urdf" / f"{obj.id}.urdf", urdf))
    copy_meshes(objects, folder / MESH_FOLDER, definition)
    written.append(folder / MESH_FOLDER)
    return written


def export_folder(
    plan: Plan,
    objects: Sequence[ObjectDef],
    folder: str | Path,
    *,
    simulation: SimParams,
    up: Literal["y", "z"] = "y",
    definition: Literal["full", "convex"] = "full",
    base_in_world: Pose | None = None,
    clearance_m: float = 0.05,
    mujoco_params: MujocoParams | None = None,
) -> dict[str, Path]:
    """Write every format into ``folder`` (replaced whole); format -> its main file."""
    folder = Path(folder)
    with atomic_directory(folder) as tmp:
        for fmt, name in FOLDER_FILES.items():
            write_format(
                fmt,
                tmp / name,
                plan,
                objects,
                simulation=simulation,
                up=up,
                definition=definition,
                base_in_world=base_in_world,
                clearance_m=clearance_m,
                mujoco_params=mujoco_params,
            )
    return {fmt: folder / name for fmt, name in FOLDER_FILES.items()}
