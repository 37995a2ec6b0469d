"""Splitting a scene mesh into objects: connected components, the ground, small fragments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class Fragment:
    """A piece of the scene that did not become an object, and why.

    Attributes
    ----------
    index : int
        Position of the piece in the scene's component order.
    reason : str
        ``"ground"``, ``"below size threshold"``, ...
    size_m : float
        Largest bounding-box extent.
    centroid_m : (3,) float
    points : int
        Vertices (mesh) or points (cloud) it held.
    source : str or None
        The file it came from, where a set is read from several files.
    """

    index: int
    reason: str
    size_m: float
    centroid_m: np.ndarray
    points: int
    source: str | None = None

    def to_dict(self) -> dict:
        data = {
            "index": self.index,
            "reason": self.reason,
            "size_m": self.size_m,
            "centroid_m": np.round(self.centroid_m, 6).tolist(),
            "points": self.points,
        }
        if self.source is not None:
            data["source"] = self.source
        return data


def split_components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected components (by shared vertices after merging duplicates), in a deterministic
    order: by the lowest vertex index each component uses in the merged mesh."""
    merged = mesh.copy()
    merged.merge_vertices()
    labels = trimesh.graph.connected_component_labels(
        merged.face_adjacency, node_count=len(merged.faces)
    )
    components = []
    for label in np.unique(labels):
        faces = merged.faces[labels == label]
        used = np.unique(faces)
        remap = np.full(len(merged.vertices), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        components.append(
            (int(used[0]), trimesh.Trimesh(merged.vertices[used], remap[faces], process=False))
        )
    components.sort(key=lambda item: item[0])
    return [component for _, component in components]


def ground_component(
    components: list[trimesh.Trimesh], *, flatness: float = 0.1, min_cover: float = 0.9
) -> int | None:
    """Index of the component that is the ground, or None.

    The ground is a flat component (thickness along its direction of least spread at most
    ``flatness`` times its second extent) whose outline, in its own plane, contains the
    centroids of at least ``min_cover`` of the other components, all of them on one side of it.
    The largest such component wins.
    """
    if len(components) < 2:
        return None
    centroids = np.array([c.vertices.mean(axis=0) for c in components])
    best, best_area = None, 0.0
    for index, part in enumerate(components):
        vertices = part.vertices
        centre = vertices.mean(axis=0)
        _, _, vt = np.linalg.svd(vertices - centre, full_matrices=False)
        local = (vertices - centre) @ vt.T
        extent = np.ptp(local, axis=0)
        if extent[1] <= 0 or extent[2] > flatness * extent[1]:
            continue
        others = np.delete(centroids, index, axis=0)
        rel = (others - centre) @ vt.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        inside = np.all((rel[:, :2] >= lo[:2]) & (rel[:, :2] <= hi[:2]), axis=1)
        side = np.sign(rel[:, 2] - 0.5 * (lo[2] + hi[2]))
        one_side = max(np.count_nonzero(side > 0), np.count_nonzero(side < 0))
        if inside.mean() >= min_cover and one_side >= min_cover * len(others):
            area = extent[0] * extent[1]
            if area > best_area:
                best, best_area = index, area
    return best
