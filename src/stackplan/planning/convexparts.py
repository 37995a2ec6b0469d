"""An object's convex collision parts as plane sets, for geometric contact points.

Physics collides an object through its convex parts (the coarse or fine decomposition written
by ``stackplan preprocess``). Each part is the intersection of the half-spaces of its faces, so
the signed distance of a point to the part is at least the largest of its plane distances (and
exactly that inside and next to a face). That is enough to find the corners of one body that
touch another: the polygon of support the engine's four-point manifold cannot give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from stackplan.assets.objectdef import ObjectDef
from stackplan.physics.pose import Pose

_PART_KEYS = {"convex": "convex_parts", "full": "fine_parts"}


@dataclass(frozen=True)
class ConvexParts:
    """Convex parts of one body in some frame.

    Attributes
    ----------
    vertices : (n, 3) float
        Corners of every part, part after part.
    vertex_starts : (k,) int
        Index of each part's first corner in ``vertices``.
    normals : (m, 3) float
        Outward unit normals of every face plane, part after part.
    offsets : (m,) float
        ``normals[i] . x = offsets[i]`` on plane ``i``.
    starts : (k,) int
        Index of each part's first plane in ``normals``.
    """

    vertices: np.ndarray
    vertex_starts: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    starts: np.ndarray

    def placed(self, pose: Pose) -> ConvexParts:
        """The parts moved from the object frame by ``pose``."""
        rotation = pose.rotation.as_matrix()
        normals = self.normals @ rotation.T
        return ConvexParts(
            vertices=self.vertices @ rotation.T + pose.position,
            vertex_starts=self.vertex_starts,
            normals=normals,
            offsets=self.offsets + normals @ pose.position,
            starts=self.starts,
        )

    def _ranges(self, starts: np.ndarray, total: int) -> list[slice]:
        ends = [*starts[1:].tolist(), total]
        return [slice(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]

    def distance(self, points: np.ndarray, *, reach_m: float = 0.01) -> np.ndarray:
        """(p,) float: signed distance bound of ``points`` (p, 3) to the union of the parts.

        Exact inside a part and where the nearest feature is a face; a lower bound near edges
        and corners. Points farther than ``reach_m`` from a part's bounding box are not
        measured against it (their distance is reported as ``inf`` if no part is near).
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        best = np.full(len(points), np.inf)
        if len(points) == 0:
            return best
        corner_ranges = self._ranges(self.vertex_starts, len(self.vertices))
        plane_ranges = self._ranges(self.starts, len(self.normals))
        for corners, planes in zip(corner_ranges, plane_ranges, strict=True):
            box = self.vertices[corners]
            low, high = box.min(axis=0) - reach_m, box.max(axis=0) + reach_m
            near = np.flatnonzero(np.all((points >= low) & (points <= high), axis=1))
            if len(near) == 0:
                continue
            depth = (points[near] @ self.normals[planes].T - self.offsets[planes]).max(axis=1)
            best[near] = np.minimum(best[near], depth)
        return best

    def vertical_extent(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where vertical lines through ``xy`` (p, 2) enter and leave the union of the parts.

        A vertical line meets a convex part in the interval between its lowest upward-facing
        and highest downward-facing plane crossings (if it passes inside every vertical
        plane).

        Returns
        -------
        bottom, top : (p,) float
            Lowest and highest point of the union on each line (``inf`` and ``-inf`` where
            the line misses every part).
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        bottom = np.full(len(xy), np.inf)
        top = np.full(len(xy), -np.inf)
        for corners, planes in zip(
            self._ranges(self.vertex_starts, len(self.vertices)),
            self._ranges(self.starts, len(self.normals)),
            strict=True,
        ):
            box = self.vertices[corners]
            near = np.flatnonzero(
                np.all((xy >= box.min(axis=0)[:2]) & (xy <= box.max(axis=0)[:2]), axis=1)
            )
            if len(near) == 0:
                continue
            normal = self.normals[planes]
            # height where each line crosses each plane: (d - n_x x - n_y y) / n_z
            rest = self.offsets[planes] - xy[near] @ normal[:, :2].T  # (q, m)
            nz = normal[:, 2]
            up, down, side = nz > 1e-9, nz < -1e-9, np.abs(nz) <= 1e-9
            high = (rest[:, up] / nz[up]).min(axis=1, initial=np.inf)
            low = (rest[:, down] / nz[down]).max(axis=1, initial=-np.inf)
            inside = np.all(rest[:, side] >= -1e-12, axis=1) & (low <= high)
            hit = near[inside]
            bottom[hit] = np.minimum(bottom[hit], low[inside])
            top[hit] = np.maximum(top[hit], high[inside])
        return bottom, top

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: bounding box of all corners."""
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])


def convex_parts(meshes: list[trimesh.Trimesh]) -> ConvexParts:
    """Plane sets of convex meshes (each is replaced by its convex hull)."""
    vertices, normals, offsets, starts, vertex_starts = [], [], [], [], []
    count = corners = 0
    for mesh in meshes:
        hull = mesh.convex_hull
        face_normals = np.asarray(hull.face_normals, dtype=float)
        origins = np.asarray(hull.vertices, dtype=float)[np.asarray(hull.faces)[:, 0]]
        starts.append(count)
        count += len(face_normals)
        vertex_starts.append(corners)
        corners += len(hull.vertices)
        vertices.append(np.asarray(hull.vertices, dtype=float))
        normals.append(face_normals)
        offsets.append(np.einsum("ij,ij->i", face_normals, origins))
    return ConvexParts(
        vertices=np.vstack(vertices),
        vertex_starts=np.asarray(vertex_starts, dtype=int),
        normals=np.vstack(normals),
        offsets=np.concatenate(offsets),
        starts=np.asarray(starts, dtype=int),
    )


def collision_parts(obj: ObjectDef, definition: str) -> ConvexParts:
    """The convex parts of ``obj``'s ``definition`` ("convex" or "full"), object frame.

    Falls back to the convex hull of the full mesh when ``object.json`` lists no parts.
    """
    names = obj.metadata.get("files", {}).get(_PART_KEYS[definition], [])
    meshes = [
        trimesh.load(obj.folder / name, force="mesh", process=False)
        for name in names
        if (obj.folder / name).is_file()
    ]
    if not meshes:
        meshes = [obj.load_mesh()]
    return convex_parts(meshes)


def _gaps(upper: ConvexParts, lower: ConvexParts | None, xy: np.ndarray) -> np.ndarray:
    """(p,) vertical gap between ``upper``'s underside and ``lower``'s top (or the ground) at
    ``xy`` (p, 2); ``nan`` where a vertical line misses either body."""
    bottom, _ = upper.vertical_extent(xy)
    floor = np.zeros(len(xy)) if lower is None else lower.vertical_extent(xy)[1]
    gap = bottom - floor
    gap[~np.isfinite(gap)] = np.nan
    return gap


def contact_region(
    upper: ConvexParts,
    lower: ConvexParts | None,
    *,
    band_m: float,
    spacing_m: float = 0.002,
    coarse_m: float = 0.006,
) -> np.ndarray:
    """(k, 2) grid points where ``upper`` rests on ``lower`` (None: the ground plane z = 0).

    On a horizontal grid over the overlap of the two bodies, the vertical gap between the
    underside of ``upper`` and the top of ``lower`` is measured; the points whose gap is within
    ``band_m`` of the smallest are the contact region. Exact up to the grid spacing, including
    contact regions whose corners are edge crossings (a box overhanging another), which no
    corner of either body marks. The grid is ``coarse_m`` first, then ``spacing_m`` in the
    coarse cells near contact.
    """
    low, high = upper.bounds[0, :2], upper.bounds[1, :2]
    if lower is not None:
        low = np.maximum(low, lower.bounds[0, :2])
        high = np.minimum(high, lower.bounds[1, :2])
    if np.any(high < low):
        return np.zeros((0, 2))
    counts = np.maximum(2, np.ceil((high - low) / coarse_m).astype(int) + 1)
    axes = [np.linspace(low[i], high[i], counts[i]) for i in range(2)]
    cell = np.array([axes[i][1] - axes[i][0] for i in range(2)])
    gx, gy = np.meshgrid(*axes)
    coarse = np.column_stack([gx.ravel(), gy.ravel()])
    gap = _gaps(upper, lower, coarse)
    if np.all(np.isnan(gap)):
        return np.zeros((0, 2))
    # refine around every coarse point that may be near contact (a slope of up to 1 in 2
    # hides up to half a cell of gap between grid points)
    near = coarse[np.nan_to_num(gap, nan=np.inf) <= np.nanmin(gap) + band_m + cell.max()]
    steps = [np.arange(-c / 2, c / 2 + 1e-12, spacing_m) for c in cell]
    ox, oy = np.meshgrid(*steps)
    offsets = np.column_stack([ox.ravel(), oy.ravel()])
    fine = (near[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    fine = np.unique(np.round(fine / (spacing_m / 4)), axis=0) * (spacing_m / 4)
    points = np.vstack([coarse, fine])
    gaps = np.concatenate([gap, _gaps(upper, lower, fine)])
    valid = ~np.isnan(gaps)
    closest = float(gaps[valid].min())
    return points[valid & (gaps <= closest + band_m)]
