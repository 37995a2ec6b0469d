"""Convex decomposition of one object mesh: CoACD or V-HACD, at a coarse and a fine level.

pybullet collides a dynamic mesh as its convex hull, so an object's collision geometry must be
a union of convex parts. The *coarse* decomposition (a few parts, often the hull itself) gives
fast collisions for search (``convex.urdf``); the *fine* decomposition follows the concavities
closely and is what ``full.urdf`` collides with (see ``docs/guide.md``).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
import trimesh
from scipy.spatial import QhullError

from stackplan import paramcheck
from stackplan.errors import GeometryError, ParameterError

log = logging.getLogger(__name__)

Level = Literal["coarse", "fine"]


@dataclass(frozen=True)
class DecompositionParams:
    """Convex decomposition settings.

    CoACD's ``threshold`` is its concavity limit (smaller = more, tighter parts); V-HACD's main
    setting is the number of hulls it may produce. Each has a coarse and a fine value.
    """

    decomposer: Literal["coacd", "vhacd"] = field(
        default="coacd", metadata={"help": "convex decomposition library"}
    )
    coacd_fine_threshold: float = field(
        default=0.03, metadata={"help": "CoACD concavity threshold of the fine (full) parts"}
    )
    coacd_coarse_threshold: float = field(
        default=0.1, metadata={"help": "CoACD concavity threshold of the coarse (convex) parts"}
    )
    coacd_mcts_iterations: int = field(
        default=100, metadata={"help": "CoACD tree-search iterations per cut"}
    )
    coacd_resolution: int = field(
        default=2000, metadata={"help": "CoACD surface samples for the concavity metric"}
    )
    coacd_preprocess_resolution: int = field(
        default=50, metadata={"help": "CoACD manifold remeshing resolution"}
    )
    vhacd_fine_hulls: int = field(
        default=16, metadata={"help": "V-HACD maximum hulls of the fine (full) parts"}
    )
    vhacd_coarse_hulls: int = field(
        default=3, metadata={"help": "V-HACD maximum hulls of the coarse (convex) parts"}
    )
    vhacd_resolution: int = field(default=100_000, metadata={"help": "V-HACD voxel count"})
    max_input_faces: int = field(
        default=4000, metadata={"help": "meshes with more faces are decimated before decomposing"}
    )
    max_parts: int = field(
        default=32, metadata={"help": "largest number of parts kept per definition"}
    )
    decomposition_seed: int = field(default=0, metadata={"help": "seed of CoACD's search"})

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        if self.decomposer not in ("coacd", "vhacd"):
            raise ParameterError(f"decomposer must be 'coacd' or 'vhacd', got {self.decomposer!r}")
        for key in ("coacd_fine_threshold", "coacd_coarse_threshold"):
            value = getattr(self, key)
            if not 0.001 <= value <= 1.0:
                raise ParameterError(f"{key} must be in [0.001, 1], got {value}")
        for key in (
            "coacd_mcts_iterations",
            "coacd_resolution",
            "coacd_preprocess_resolution",
            "vhacd_fine_hulls",
            "vhacd_coarse_hulls",
            "vhacd_resolution",
            "max_input_faces",
            "max_parts",
        ):
            if getattr(self, key) < 1:
                raise ParameterError(f"{key} must be at least 1, got {getattr(self, key)}")

    def describe(self, level: Level) -> dict:
        """The method and the parameters that matter for ``level``, for ``object.json``."""
        if self.decomposer == "coacd":
            fine = level == "fine"
            threshold = self.coacd_fine_threshold if fine else self.coacd_coarse_threshold
            parameters = {
                "threshold": threshold,
                "mcts_iterations": self.coacd_mcts_iterations,
                "resolution": self.coacd_resolution,
                "preprocess_resolution": self.coacd_preprocess_resolution,
                "seed": self.decomposition_seed,
            }
        else:
            hulls = self.vhacd_fine_hulls if level == "fine" else self.vhacd_coarse_hulls
            parameters = {"max_convex_hulls": hulls, "resolution": self.vhacd_resolution}
        parameters["max_parts"] = self.max_parts
        parameters["max_input_faces"] = self.max_input_faces
        return {"method": self.decomposer, "level": level, "parameters": parameters}

    def to_dict(self) -> dict:
        return asdict(self)


def _hulls(pieces: list[tuple[np.ndarray, np.ndarray]]) -> list[trimesh.Trimesh]:
    parts = []
    for vertices, faces in pieces:
        vertices = np.asarray(vertices, dtype=float)
        if len(vertices) < 4:
            continue
        try:
            hull = trimesh.Trimesh(vertices, np.asarray(faces).reshape(-1, 3)).convex_hull
        except (QhullError, ValueError):  # qhull rejects flat pieces; they carry no volume
            continue
        if hull.volume > 0:
            parts.append(hull)
    return parts


def _limit(parts: list[trimesh.Trimesh], max_parts: int) -> list[trimesh.Trimesh]:
    """Keep at most ``max_parts`` parts: the largest ones; the rest are merged into the hull of
    themselves, so no volume is dropped."""
    if len(parts) <= max_parts:
        return parts
    parts = sorted(parts, key=lambda p: -p.volume)
    rest = trimesh.util.concatenate(parts[max_parts - 1 :]).convex_hull
    return [*parts[: max_parts - 1], rest]


def decompose(
    mesh: trimesh.Trimesh,
    params: DecompositionParams,
    *,
    level: Level,
    name: str = "mesh",
) -> list[trimesh.Trimesh]:
    """Convex parts approximating ``mesh``, in the mesh's frame.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh; one with more than ``params.max_input_faces`` faces is decimated first
        (quadric decimation, volume kept within 1 %).
    params : DecompositionParams
    level : {"coarse", "fine"}
    name : str
        Used in error messages.

    Returns
    -------
    list of trimesh.Trimesh
        Convex parts (at least one).
    """
    if len(mesh.faces) > params.max_input_faces:
        from stackplan.geometry.pointcloud import simplify_closed

        mesh = simplify_closed(mesh, params.max_input_faces)
    if params.decomposer == "coacd":
        import coacd

        coacd.set_log_level("error")
        threshold = (
            params.coacd_fine_threshold if level == "fine" else params.coacd_coarse_threshold
        )
        pieces = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces)),
            threshold=threshold,
            max_convex_hull=params.max_parts,
            mcts_iterations=params.coacd_mcts_iterations,
            resolution=params.coacd_resolution,
            preprocess_resolution=params.coacd_preprocess_resolution,
            seed=params.decomposition_seed,
        )
    else:
        from trimesh.decomposition import convex_decomposition

        hulls = params.vhacd_fine_hulls if level == "fine" else params.vhacd_coarse_hulls
        pieces = [
            (d["vertices"], d["faces"])
            for d in convex_decomposition(
                mesh, maxConvexHulls=hulls, resolution=params.vhacd_resolution
            )
        ]
    parts = _limit(_hulls(pieces), params.max_parts)
    if not parts:
        log.warning("%s: %s gave no usable part; using the convex hull", name, params.decomposer)
        parts = [mesh.convex_hull]
    if not parts[0].is_volume:
        raise GeometryError(f"{name}: convex decomposition failed")
    return parts
