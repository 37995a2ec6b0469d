"""Height maps of surfaces on a horizontal grid, and where a lowered object first touches.

A *height map* holds, per cell of a regular x-y grid, the highest (a top, seen from above) or
the lowest (an underside, seen from below) point of a surface in that cell. Lowering an object
of underside ``B`` (heights relative to its centre of mass) straight down onto a terrain of top
``T`` stops when its centre of mass is at

    z(o) = max over the object's cells c of  T(o + c) - B(c)

for every x-y offset ``o`` at once: a sliding maximum (the discrete-convolution placement of
Wang, dos Santos and Beyer 2025, Engineering Structures 329, 119695).
:func:`contact_heights` evaluates it with a strided window view, :func:`gaps` gives the
clearance of every cell at that height, from which the first contacts and a rest follow
(:mod:`stackplan.planning.statics`).

Surfaces are represented by points sampled on them (:func:`surface_points`), so a coarse scan
mesh of large triangles is rasterised by its faces, not only its vertices. Empty cells are NaN.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.lib.stride_tricks import sliding_window_view

from stackplan.errors import GeometryError

#: Ground cells around a terrain in which an object may hang over its edge.
PAD = 160
#: Spacing of an object's surface points (:func:`union_surface_points` of its fine parts), metres:
#: half the planner's height-map cell (``stackplan.planning.placement.CELL_M``). Preprocessing
#: stores them at this spacing (``object.json`` ``files.surface_points``).
SURFACE_SPACING_M = 0.0015


@dataclass(frozen=True)
class HeightMap:
    """Heights on a grid: cell ``(i, j)`` spans ``x0 + i*cell .. x0 + (i+1)*cell`` in x, the
    same in y from ``y0``.

    Attributes
    ----------
    origin_xy : (2,) float
        World x, y of the corner of cell (0, 0), metres.
    cell_m : float
        Cell size, metres.
    z : (nx, ny) float
        Height per cell (NaN: no surface in the cell).
    """

    origin_xy: np.ndarray
    cell_m: float
    z: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.z.shape  # type: ignore[return-value]

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x (nx,) and y (ny,) of the cell centres."""
        nx, ny = self.shape
        xs = self.origin_xy[0] + (np.arange(nx) + 0.5) * self.cell_m
        ys = self.origin_xy[1] + (np.arange(ny) + 0.5) * self.cell_m
        return xs, ys

    @functools.cached_property
    def centre_grid(self) -> np.ndarray:
        """(nx * ny, 2) x, y of every cell centre, cell (i, j) at row ``i * ny + j``
        (read-only)."""
        xs, ys = self.centres()
        grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        grid.setflags(write=False)
        return grid

    def occupied(self) -> np.ndarray:
        """(nx, ny) bool: cells with a surface."""
        return np.isfinite(self.z)

    @functools.cached_property
    def _padded(self) -> np.ndarray:
        """The heights, empty cells at the ground (0), with ``PAD`` ground cells all round."""
        t = np.where(np.isfinite(self.z), self.z, 0.0)
        return np.pad(t, PAD, constant_values=0.0)

    def heights_at(self, xy: np.ndarray) -> np.ndarray:
        """(n,) the height of the cell under each world point ``xy`` (n, 2); empty cells and
        the ground around the map (``PAD`` cells) at 0."""
        xy = np.asarray(xy)
        padded = self._padded
        # column by column: numpy maps a row-major (n, 2) array many times slower
        i = np.floor((xy[:, 0] - self.origin_xy[0]) / self.cell_m).astype(np.int64) + PAD
        j = np.floor((xy[:, 1] - self.origin_xy[1]) / self.cell_m).astype(np.int64) + PAD
        return padded[i.clip(0, padded.shape[0] - 1), j.clip(0, padded.shape[1] - 1)]

    @functools.cached_property
    def gradient(self) -> tuple[np.ndarray, np.ndarray]:
        """Slopes dz/dx and dz/dy per cell (empty cells at the ground)."""
        z = np.where(np.isfinite(self.z), self.z, 0.0)
        return tuple(np.gradient(z, self.cell_m))  # type: ignore[return-value]


def surface_points(mesh: trimesh.Trimesh, *, spacing_m: float) -> np.ndarray:
    """Points covering ``mesh``'s surface at most ``spacing_m`` apart along every face.

    Each triangle is subdivided on a barycentric grid fine enough that no point of it is
    farther than ``spacing_m`` from a sample, so every cell of a height map with cells of
    twice that size that the surface crosses holds one of its points (a top is never seen
    through to the face beneath it). Deterministic.

    Returns
    -------
    points : (n, 3) float
    """
    if spacing_m <= 0:
        raise GeometryError(f"spacing_m must be positive, got {spacing_m}")
    triangles = np.asarray(mesh.triangles, dtype=float)
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    subdivisions = np.maximum(1, np.ceil(edges / spacing_m)).astype(np.int64)
    parts = [np.asarray(mesh.vertices, dtype=float)]
    for n in np.unique(subdivisions):
        weights = _barycentric_grid(int(n))  # (k, 3)
        group = triangles[subdivisions == n]  # (t, 3, 3)
        parts.append(np.einsum("kv,tvd->tkd", weights, group).reshape(-1, 3))
    return np.vstack(parts)


@functools.lru_cache(maxsize=256)
def _barycentric_grid(n: int) -> np.ndarray:
    """(k, 3) read-only barycentric coordinates of the points of a triangle cut ``n`` times
    along each edge (made once per ``n``: every part of every stone uses the same few)."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    a, b = i[keep] / n, j[keep] / n
    weights = np.column_stack([a, b, 1.0 - a - b])
    weights.setflags(write=False)
    return weights


def union_surface_points(parts: list[trimesh.Trimesh], *, spacing_m: float) -> np.ndarray:
    """Points covering the outer surface of a union of convex ``parts`` (an object's collision
    parts), at most ``spacing_m`` apart: each part's :func:`surface_points` less those inside
    another part or on a face two parts share.

    Returns
    -------
    points : (n, 3) float
    """
    planes = []
    for part in parts:
        normals = np.asarray(part.face_normals, dtype=float)
        offsets = np.einsum("ij,ij->i", normals, np.asarray(part.triangles)[:, 0])
        planes.append((normals, offsets, np.asarray(part.bounds, dtype=float)))
    kept = []
    for index, part in enumerate(parts):
        points = surface_points(part, spacing_m=spacing_m)
        x, y, z = points.T.copy()  # each coordinate contiguous, for the box tests
        own = planes[index][2]
        outside = np.ones(len(points), dtype=bool)
        for other, (normals, offsets, bounds) in enumerate(planes):
            if other == index or not _boxes_overlap(own, bounds):
                continue
            low, high = bounds[0] - 1e-4, bounds[1] + 1e-4
            near = np.flatnonzero(
                outside
                & (x >= low[0])
                & (x <= high[0])
                & (y >= low[1])
                & (y <= high[1])
                & (z >= low[2])
                & (z <= high[2])
            )
            if len(near) == 0:
                continue
            # inside the other part, or on one of its faces (a face two parts share): below
            # every face's plane; heights (faces, points), each point's column reduced at once
            heights = normals @ points[near].T
            heights -= offsets[:, None]
            outside[near[heights.max(axis=0) < 1e-4]] = False
        kept.append(points[outside])
    return np.vstack(kept)


def _boxes_overlap(a: np.ndarray, b: np.ndarray, pad_m: float = 1e-4) -> bool:
    """Do the axis-aligned boxes ``a`` and ``b`` ((2, 3): lower and upper corners) overlap,
    each grown by ``pad_m``? Parts whose boxes are apart hide none of each other's points."""
    return bool(np.all(a[0] <= b[1] + 2 * pad_m) and np.all(b[0] <= a[1] + 2 * pad_m))


def rasterize(
    points: np.ndarray,
    *,
    cell_m: float,
    upward: bool,
    origin_xy: np.ndarray | None = None,
    shape: tuple[int, int] | None = None,
) -> HeightMap:
    """The height map of ``points`` (n, 3): the highest point per cell when ``upward`` (a top
    seen from above), else the lowest (an underside seen from below).

    Without ``origin_xy`` and ``shape`` the grid just covers the points, its origin on a
    multiple of ``cell_m`` (so maps of one cell size share cell boundaries); points outside a
    given grid are ignored.
    """
    points = np.asarray(points, dtype=float)
    # column by column: numpy reduces and maps a row-major (n, 2) slice many times slower
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    if origin_xy is None or shape is None:
        lo = np.floor(np.array([x.min(), y.min()]) / cell_m) * cell_m
        hi = np.array([x.max(), y.max()])
        origin_xy = lo
        shape = tuple(int(v) for v in np.floor((hi - lo) / cell_m) + 1)  # type: ignore[assignment]
    origin_xy = np.asarray(origin_xy, dtype=float)
    nx, ny = shape
    ix = np.floor((x - origin_xy[0]) / cell_m).astype(np.int64)
    iy = np.floor((y - origin_xy[1]) / cell_m).astype(np.int64)
    flat = ix * ny + iy
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    if not inside.all():  # (on a grid of the points' own, nearly always all are inside)
        flat, z = flat[inside], z[inside]
    if upward:
        grid = np.full(nx * ny, -np.inf)
        np.maximum.at(grid, flat, z)
        grid[np.isneginf(grid)] = np.nan
    else:
        grid = np.full(nx * ny, np.inf)
        np.minimum.at(grid, flat, z)
        grid[np.isposinf(grid)] = np.nan
    return HeightMap(
        origin_xy=origin_xy, cell_m=float(cell_m), z=_fill_holes(grid.reshape(nx, ny), upward)
    )


def _fill_holes(z: np.ndarray, upward: bool) -> np.ndarray:
    """Empty cells with at least 5 of their 8 neighbours occupied are holes inside a surface
    (a steep face between samples): they take their neighbours' highest (top) or lowest
    (underside) height."""
    filled = np.isfinite(z)
    nx, ny = z.shape
    padded = np.full((nx + 2, ny + 2), np.nan)  # a border of empty cells
    padded[1:-1, 1:-1] = np.where(filled, z, np.nan)
    stack = np.stack(
        [
            padded[1 + di : 1 + di + nx, 1 + dj : 1 + dj + ny]
            for di in (-1, 0, 1)
            for dj in (-1, 0, 1)
            if di or dj
        ]
    )
    count = np.isfinite(stack).sum(axis=0)
    holes = ~filled & (count >= 5)
    if not holes.any():
        return z
    value = (np.fmax if upward else np.fmin).reduce(stack, axis=0)  # NaN-skipping
    return np.where(holes, value, z)


def underside(points: np.ndarray, *, cell_m: float) -> HeightMap:
    """The underside of an object whose centre of mass is at the origin, in a grid whose origin
    is on a multiple of ``cell_m`` from the centre of mass (so cell offsets are exact moves of
    the centre of mass)."""
    return rasterize(np.asarray(points, dtype=float), cell_m=cell_m, upward=False)


def first_touch(
    terrain: HeightMap, under: HeightMap, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-mass height at which an object of underside ``under`` (heights relative to its
    centre of mass, its grid's origin relative to the centre of mass) first touches
    ``terrain`` when lowered with its centre of mass over each of ``offsets``.

    Parameters
    ----------
    terrain : HeightMap
        World top surface; empty cells count as the ground (height 0).
    under : HeightMap
        Same cell size as ``terrain``.
    offsets : (k, 2) int
        Terrain cell indices at which the object's grid origin is put: the centre of mass is
        then at ``terrain.origin_xy + offsets * cell - under.origin_xy`` .

    Returns
    -------
    z : (k,) float
        Centre-of-mass heights (the sliding maximum of ``T - B``).
    gap : (k, h, w) float
        Clearance of every underside cell above the terrain at that height (NaN: no
        underside).
    """
    window = windows(terrain, under, offsets)
    drop = window - np.where(np.isfinite(under.z), under.z, np.inf)[None]
    z = drop.reshape(len(offsets), -1).max(axis=1)
    return z, z[:, None, None] + under.z[None] - window


def contact_heights(terrain: HeightMap, under: HeightMap, offsets: np.ndarray) -> np.ndarray:
    """(k,) the centre-of-mass heights of :func:`first_touch`."""
    return first_touch(terrain, under, offsets)[0]


def windows(terrain: HeightMap, under: HeightMap, offsets: np.ndarray) -> np.ndarray:
    """(k, h, w) terrain heights under the object's grid at each of ``offsets`` (empty
    terrain cells and cells beyond it are the ground, 0)."""
    if abs(terrain.cell_m - under.cell_m) > 1e-8 + 1e-5 * abs(under.cell_m):  # np.isclose's
        raise GeometryError("terrain and underside need the same cell size")
    h, w = under.shape
    if h > PAD or w > PAD:
        raise GeometryError(f"an underside of {h} x {w} cells is wider than the padding {PAD}")
    view = sliding_window_view(terrain._padded, (h, w))
    offsets = np.asarray(offsets, dtype=np.int64) + PAD
    if (
        (offsets < 0).any()
        or (offsets[:, 0] >= view.shape[0]).any()
        or (offsets[:, 1] >= view.shape[1]).any()
    ):
        raise GeometryError("offsets fall outside the terrain and its padding")
    return view[offsets[:, 0], offsets[:, 1]]


def gaps(terrain: HeightMap, under: HeightMap, offset: np.ndarray, com_z: float) -> np.ndarray:
    """(h, w) clearance between the object's underside and the terrain per cell of the object's
    grid, with the object's centre of mass at ``com_z`` over ``offset`` (NaN: no underside)."""
    window = windows(terrain, under, np.asarray(offset).reshape(1, 2))[0]
    return com_z + under.z - window


def cell_offset(terrain: HeightMap, under: HeightMap, com_xy: np.ndarray) -> np.ndarray:
    """(2,) int: the offset that puts the object's centre of mass nearest ``com_xy``."""
    corner = np.asarray(com_xy, dtype=float) + under.origin_xy - terrain.origin_xy
    return np.round(corner / terrain.cell_m).astype(np.int64)


def com_xy_of(terrain: HeightMap, under: HeightMap, offsets: np.ndarray) -> np.ndarray:
    """(k, 2) world x, y of the centre of mass at each of ``offsets``."""
    return terrain.origin_xy + np.asarray(offsets) * terrain.cell_m - under.origin_xy
