"""Mass properties of a closed mesh at uniform density, and the object frame.

The object frame has its origin at the centre of mass and its axes along the principal axes of
inertia, ordered by increasing moment, right-handed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from stackplan.errors import GeometryError
from stackplan.text import plural


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of one object.

    Attributes
    ----------
    volume_m3, mass_kg, density_kg_m3 : float
    center_of_mass_m : (3,) float
        Centre of mass in the *source* frame (the scan's).
    inertia_diagonal_kg_m2 : (3,) float
        Principal moments about the centre of mass.
    scan_from_object : (4, 4) float
        Homogeneous transform taking object-frame points to source-frame points.
    method : str
        How the properties were computed (``"closed-mesh"`` or a fallback's name).
    """

    volume_m3: float
    mass_kg: float
    density_kg_m3: float
    center_of_mass_m: np.ndarray
    inertia_diagonal_kg_m2: np.ndarray
    scan_from_object: np.ndarray
    method: str = "closed-mesh"


def principal_frame(
    mesh: trimesh.Trimesh, density_kg_m3: float, *, name: str = "mesh"
) -> tuple[trimesh.Trimesh, MassProperties]:
    """Express a closed mesh in its object frame and return it with its mass properties.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed (watertight, consistently wound) mesh in the source frame, metres.
    density_kg_m3 : float
        Uniform density.
    name : str
        Used in error messages.

    Returns
    -------
    moved : trimesh.Trimesh
        A copy of ``mesh`` in the object frame.
    props : MassProperties
    """
    if density_kg_m3 <= 0 or not np.isfinite(density_kg_m3):
        raise GeometryError(f"{name}: density must be positive, got {density_kg_m3!r}")
    volume = float(mesh.volume)
    if not np.isfinite(volume) or volume <= 1e-12:
        raise GeometryError(f"{name}: zero or negative volume ({volume:.3g} m^3)")
    com = np.asarray(mesh.center_mass, dtype=float)
    # inertia per unit density about the centre of mass, in source axes
    inertia = np.asarray(mesh.moment_inertia, dtype=float) * (density_kg_m3 / mesh.density)
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    scan_from_object = np.eye(4)
    scan_from_object[:3, :3] = axes
    scan_from_object[:3, 3] = com
    moved = mesh.copy()
    moved.apply_transform(np.linalg.inv(scan_from_object))
    props = MassProperties(
        volume_m3=volume,
        mass_kg=volume * density_kg_m3,
        density_kg_m3=float(density_kg_m3),
        center_of_mass_m=com,
        inertia_diagonal_kg_m2=np.clip(moments, 1e-12, None),
        scan_from_object=scan_from_object,
    )
    return moved, props


def close_mesh(
    mesh: trimesh.Trimesh, *, name: str = "mesh", resolution: int = 64
) -> tuple[trimesh.Trimesh, str, list[str]]:
    """Repair a mesh so that its mass properties are defined, and say how.

    Duplicate vertices are merged, degenerate and duplicate faces removed, the winding made
    consistent with outward normals and small holes filled. A mesh still open after that (a
    scan with a missing patch) is replaced by a closed surface reconstructed from samples of it
    (:func:`stackplan.geometry.pointcloud.reconstruct_surface`), which closes the gap smoothly;
    its mass properties are then those of that surface.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    name : str
        Used in error messages and notes.
    resolution : int
        Grid cells along the largest extent for the open-mesh fallback.

    Returns
    -------
    closed : trimesh.Trimesh
    method : str
        ``"closed-mesh"``, ``"closed-mesh (holes filled)"`` or
        ``"reconstructed-surface (open mesh)"``.
    notes : list of str
        What was repaired.

    Raises
    ------
    GeometryError
        The mesh has (almost) no volume: all its vertices lie in one plane or on one line.
    """
    work = mesh.copy()
    work.merge_vertices()
    work.update_faces(work.nondegenerate_faces())
    work.update_faces(work.unique_faces())
    work.remove_unreferenced_vertices()
    notes: list[str] = []
    if len(work.faces) < 4:
        raise GeometryError(f"{name}: zero volume (only {plural(len(work.faces), 'usable face')})")
    centred = work.vertices - work.vertices.mean(axis=0)
    spread = np.linalg.svd(centred, compute_uv=False)
    extent = float(np.max(np.ptp(work.vertices, axis=0)))
    thickness = float(np.ptp(centred @ np.linalg.svd(centred, full_matrices=False)[2][2]))
    if spread[2] <= 1e-9 * max(spread[0], 1e-30) or thickness <= 1e-4 * extent:
        raise GeometryError(f"{name}: zero volume (a flat or degenerate surface)")
    trimesh.repair.fix_winding(work)
    if work.is_watertight:
        trimesh.repair.fix_inversion(work)
        if work.volume > 0:
            return work, "closed-mesh", notes
    filled = work.copy()
    if trimesh.repair.fill_holes(filled) and filled.is_watertight:
        trimesh.repair.fix_normals(filled)
        if filled.volume > 0:
            notes.append("small holes were filled")
            return filled, "closed-mesh (holes filled)", notes
    from stackplan.geometry.pointcloud import reconstruct_surface

    count = int(np.clip(work.area / (extent / resolution) ** 2 * 2, 2_000, 60_000))
    samples, _ = trimesh.sample.sample_surface_even(work, count, seed=np.random.default_rng(0))
    if len(samples) < 100:
        samples, _ = trimesh.sample.sample_surface(work, count, seed=np.random.default_rng(0))
    closed = reconstruct_surface(samples, resolution=resolution)
    notes.append(
        "the mesh is open (holes too large to fill); mass properties are those of a closed "
        "surface reconstructed from samples of it"
    )
    return closed, "reconstructed-surface (open mesh)", notes
