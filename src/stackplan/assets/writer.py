"""Writing object folders and manifests. Callers choose where; atomicity is the caller's
(``stackplan.fileio.atomic_directory``) so a whole set appears at once."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from stackplan.assets.objectdef import (
    DEFAULT_FRICTION,
    DEFAULT_RESTITUTION,
    FORMAT_VERSION,
    MANIFEST_FORMAT,
    MANIFEST_NAME,
    OBJECT_FORMAT,
    OBJECT_JSON_NAME,
    SURFACE_POINTS_NAME,
    fine_part_meshes,
)
from stackplan.assets.urdf import urdf_text
from stackplan.fileio import atomic_write_json, atomic_write_npy, atomic_write_text, sha256_file
from stackplan.geometry.heightmap import SURFACE_SPACING_M, union_surface_points
from stackplan.geometry.massprops import MassProperties


@dataclass(frozen=True)
class ObjectFiles:
    """Paths written for one object."""

    folder: Path
    object_json: Path
    convex_urdf: Path
    full_urdf: Path
    mesh: Path
    surface_points: Path


def _write_parts(folder: Path, sub: str, parts: Sequence[trimesh.Trimesh]) -> list[str]:
    names = []
    (folder / sub).mkdir(parents=True, exist_ok=True)
    for index, part in enumerate(parts):
        rel = f"{sub}/part_{index:03d}.obj"
        atomic_write_text(
            folder / rel, trimesh.exchange.obj.export_obj(part, include_normals=False)
        )
        names.append(rel)
    return names


def write_object_folder(
    folder: str | Path,
    *,
    object_id: str,
    mesh: trimesh.Trimesh,
    convex_parts: Sequence[trimesh.Trimesh],
    fine_parts: Sequence[trimesh.Trimesh],
    props: MassProperties,
    friction: float = DEFAULT_FRICTION,
    restitution: float = DEFAULT_RESTITUTION,
    metadata: Mapping[str, Any] | None = None,
) -> ObjectFiles:
    """Write one object's folder: meshes, two URDFs, the surface points and ``object.json``.

    ``mesh`` and every part must already be in the object frame (see
    :func:`stackplan.geometry.massprops.principal_frame`). ``metadata`` is merged into
    ``object.json`` (source scan, its hash, decomposition method and parameters, notes).

    The surface points (``surface.npy``: :func:`stackplan.geometry.heightmap.union_surface_points`
    of the fine parts at :data:`~stackplan.geometry.heightmap.SURFACE_SPACING_M`, what the
    ``contact`` planner lowers) are computed from the parts as read back from their OBJ files,
    so they are the very points the planner would compute from the folder.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        folder / "full.obj", trimesh.exchange.obj.export_obj(mesh, include_normals=False)
    )
    convex = _write_parts(folder, "convex", convex_parts)
    fine = _write_parts(folder, "fine", fine_parts)
    common = dict(
        mass_kg=props.mass_kg,
        inertia_diagonal_kg_m2=props.inertia_diagonal_kg_m2,
        visual_mesh="full.obj",
        friction=friction,
        restitution=restitution,
    )
    atomic_write_text(
        folder / "convex.urdf", urdf_text(object_id, collision_meshes=convex, **common)
    )
    atomic_write_text(folder / "full.urdf", urdf_text(object_id, collision_meshes=fine, **common))
    files: dict[str, Any] = {"mesh": "full.obj", "fine_parts": fine}
    points = union_surface_points(fine_part_meshes(folder, files), spacing_m=SURFACE_SPACING_M)
    atomic_write_npy(folder / SURFACE_POINTS_NAME, points)
    bounds = np.asarray(mesh.bounds, dtype=float)
    data: dict[str, Any] = {
        "format": OBJECT_FORMAT,
        "version": FORMAT_VERSION,
        "id": object_id,
        "volume_m3": props.volume_m3,
        "mass_kg": props.mass_kg,
        "density_kg_m3": props.density_kg_m3,
        "center_of_mass_m": props.center_of_mass_m,
        "inertia_diagonal_kg_m2": props.inertia_diagonal_kg_m2,
        "scan_from_object": props.scan_from_object,
        "mass_properties_method": props.method,
        "bounds_m": bounds,
        "extents_m": bounds[1] - bounds[0],
        "watertight": bool(mesh.is_watertight),
        "physics": {"friction": friction, "restitution": restitution},
        "parts": {"convex": len(convex), "fine": len(fine)},
        "files": {
            "mesh": "full.obj",
            "convex_urdf": "convex.urdf",
            "full_urdf": "full.urdf",
            "convex_parts": convex,
            "fine_parts": fine,
            "surface_points": {"file": SURFACE_POINTS_NAME, "spacing_m": SURFACE_SPACING_M},
        },
    }
    if metadata:
        data.update(metadata)
    atomic_write_json(folder / OBJECT_JSON_NAME, data)
    return ObjectFiles(
        folder=folder,
        object_json=folder / OBJECT_JSON_NAME,
        convex_urdf=folder / "convex.urdf",
        full_urdf=folder / "full.urdf",
        mesh=folder / "full.obj",
        surface_points=folder / SURFACE_POINTS_NAME,
    )


def write_manifest(
    root: str | Path,
    folders: Sequence[str],
    *,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``objects.json`` listing the object folders (relative to ``root``) with hashes."""
    root = Path(root)
    entries = []
    for rel in folders:
        json_path = root / rel / OBJECT_JSON_NAME
        import json

        object_id = json.loads(json_path.read_text(encoding="utf-8"))["id"]
        entries.append({"id": object_id, "folder": rel, "sha256": sha256_file(json_path)})
    data: dict[str, Any] = {"format": MANIFEST_FORMAT, "version": FORMAT_VERSION}
    if metadata:
        data.update(metadata)
    data["objects"] = entries
    return atomic_write_json(root / MANIFEST_NAME, data)


def write_convex_object(
    folder: str | Path,
    object_id: str,
    mesh: trimesh.Trimesh,
    *,
    density_kg_m3: float = 2650.0,
    friction: float = DEFAULT_FRICTION,
    restitution: float = DEFAULT_RESTITUTION,
) -> ObjectFiles:
    """Write a *convex* mesh (a box, a sphere, a wedge) as an object: the mesh is its own
    decomposition, coarse and fine. Used for test fixtures and primitive scenes."""
    from stackplan.geometry.massprops import principal_frame

    moved, props = principal_frame(mesh, density_kg_m3, name=object_id)
    return write_object_folder(
        folder,
        object_id=object_id,
        mesh=moved,
        convex_parts=[moved],
        fine_parts=[moved],
        props=props,
        friction=friction,
        restitution=restitution,
        metadata={"decomposition": {"method": "none (convex input)", "parameters": {}}},
    )


def write_convex_set(
    root: str | Path,
    meshes: Mapping[str, trimesh.Trimesh],
    *,
    density_kg_m3: float = 2650.0,
    friction: float = DEFAULT_FRICTION,
    restitution: float = DEFAULT_RESTITUTION,
) -> Path:
    """Write an objects set of convex meshes (id -> mesh) with its manifest; returns ``root``.

    For test fixtures and primitive scenes (boxes, wedges, spheres); scanned objects go through
    ``stackplan preprocess`` instead.
    """
    root = Path(root)
    for object_id, mesh in meshes.items():
        write_convex_object(
            root / object_id,
            object_id,
            mesh,
            density_kg_m3=density_kg_m3,
            friction=friction,
            restitution=restitution,
        )
    write_manifest(root, list(meshes), metadata={"source": {"kind": "primitives"}})
    return root
