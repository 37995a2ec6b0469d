"""From a bare point cloud to closed object meshes.

Stages (each a function of arrays in, arrays out):

1. :func:`voxel_downsample` averages the points in each cell of a regular grid (bounded memory
   and less sensor noise for the stages after it);
2. :func:`remove_outliers` drops points whose mean distance to their neighbours is far above
   the cloud's typical spacing (statistical outlier removal);
3. :func:`fit_plane_ransac` finds the ground plane (RANSAC, then a least-squares refit on the
   inliers); its inliers are removed;
4. :func:`cluster_points` splits the rest into objects: connected components of the graph that
   links points closer than a distance;
5. :func:`reconstruct_surface` turns one cluster into a closed mesh: normals from local PCA,
   oriented consistently by propagation along a minimum spanning tree (Hoppe et al. 1992,
   *Surface reconstruction from unorganized points*), a signed distance field on a grid that
   averages the distances to the tangent planes of the nearest points, and scikit-image's
   marching cubes on that field. An object that rested on the ground has no points under it;
   its underside is closed by the ground plane under its lowest ring of points.

Every function is deterministic; RANSAC takes an explicit :class:`numpy.random.Generator`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import sparse
from scipy.spatial import ConvexHull, QhullError, cKDTree

from stackplan.errors import GeometryError


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . x = offset`` with a unit ``normal`` (3,) pointing up (away from the
    side holding most of the other points)."""

    normal: np.ndarray
    offset: float

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of (n, 3) points above the plane, (n,)."""
        return points @ self.normal - self.offset

    def to_dict(self) -> dict:
        return {"normal": self.normal.tolist(), "offset_m": float(self.offset)}


def voxel_downsample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Mean of the points in each occupied cube of side ``voxel_m``.

    Parameters
    ----------
    points : (n, 3) float
    voxel_m : float

    Returns
    -------
    (k, 3) float, k <= n, in a deterministic order (sorted by cell).
    """
    if voxel_m <= 0 or len(points) == 0:
        return np.asarray(points, dtype=float)
    cells = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
    dims = cells.max(axis=0) + 1
    keys = np.ravel_multi_index(cells.T, dims)
    unique, inverse = np.unique(keys, return_inverse=True)
    counts = np.bincount(inverse, minlength=len(unique)).astype(float)
    out = np.empty((len(unique), 3))
    for axis in range(3):
        out[:, axis] = np.bincount(inverse, weights=points[:, axis], minlength=len(unique))
    return out / counts[:, None]


def remove_outliers(points: np.ndarray, *, neighbours: int = 8, std_ratio: float = 3.0):
    """Keep points whose mean distance to their ``neighbours`` nearest points is at most the
    cloud's mean of that distance plus ``std_ratio`` standard deviations.

    Returns
    -------
    keep : (n,) bool
    """
    if len(points) <= neighbours + 1:
        return np.ones(len(points), dtype=bool)
    distances, _ = cKDTree(points).query(points, k=neighbours + 1)
    mean = distances[:, 1:].mean(axis=1)
    return mean <= mean.mean() + std_ratio * mean.std()


def median_spacing(points: np.ndarray, rng: np.random.Generator, *, sample: int = 20_000):
    """Median distance from a point to its nearest neighbour (on a random subset of at most
    ``sample`` points), metres."""
    if len(points) < 2:
        return 0.0
    subset = points
    if len(points) > sample:
        subset = points[rng.choice(len(points), size=sample, replace=False)]
    distances, _ = cKDTree(points).query(subset, k=2)
    return float(np.median(distances[:, 1]))


def fit_plane_ransac(
    points: np.ndarray,
    rng: np.random.Generator,
    *,
    threshold_m: float,
    iterations: int = 300,
    sample_size: int = 50_000,
) -> tuple[Plane, np.ndarray]:
    """Fit the plane with the most inliers (RANSAC), refit it to its inliers by least squares.

    Parameters
    ----------
    points : (n, 3) float
    rng : numpy.random.Generator
    threshold_m : float
        Largest distance of an inlier from the plane.
    iterations : int
        Random three-point hypotheses tried.
    sample_size : int
        Hypotheses are scored on a random subset of this many points (all points if fewer).

    Returns
    -------
    plane : Plane
        Oriented so that most non-inlier points lie above it.
    inliers : (n,) bool
    """
    if len(points) < 3:
        raise GeometryError("a plane needs at least three points")
    subset = points
    if len(points) > sample_size:
        subset = points[rng.choice(len(points), size=sample_size, replace=False)]
    best_count, best = -1, None
    for _ in range(iterations):
        a, b, c = subset[rng.choice(len(subset), size=3, replace=False)]
        normal = np.cross(b - a, c - a)
        length = np.linalg.norm(normal)
        if length < 1e-12:
            continue
        normal /= length
        count = int(np.count_nonzero(np.abs(subset @ normal - normal @ a) < threshold_m))
        if count > best_count:
            best_count, best = count, (normal, float(normal @ a))
    if best is None:
        raise GeometryError("all sampled point triples are collinear; no plane found")
    normal, offset = best
    inliers = np.abs(points @ normal - offset) < threshold_m
    # least-squares refit: the normal is the direction of least spread of the inliers
    centre = points[inliers].mean(axis=0)
    _, _, vt = np.linalg.svd(points[inliers] - centre, full_matrices=False)
    normal = vt[2] / np.linalg.norm(vt[2])
    offset = float(normal @ centre)
    inliers = np.abs(points @ normal - offset) < threshold_m
    rest = points[~inliers]
    if len(rest) and np.median(rest @ normal - offset) < 0:
        normal, offset = -normal, -offset
    return Plane(normal=normal, offset=offset), inliers


def cluster_points(points: np.ndarray, *, distance_m: float) -> np.ndarray:
    """Label the connected components of the graph linking points closer than ``distance_m``.

    Returns
    -------
    labels : (n,) int
        Component of each point, numbered by decreasing component size (0 = largest).
    """
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points).query_pairs(distance_m, output_type="ndarray")
    graph = sparse.coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
        shape=(len(points), len(points)),
    )
    _, labels = sparse.csgraph.connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    # stable renumbering: by decreasing size, ties by first appearance
    first = np.full(len(sizes), len(points))
    np.minimum.at(first, labels, np.arange(len(points)))
    order = np.lexsort((first, -sizes))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[labels]


def estimate_normals(points: np.ndarray, *, neighbours: int = 16) -> np.ndarray:
    """Unit normals from the PCA of each point's neighbourhood, consistently oriented.

    Orientation propagates along the minimum spanning tree of the neighbour graph weighted by
    ``1 - |n_i . n_j|`` (Hoppe et al. 1992), from the point farthest from the centroid, whose
    normal is turned away from the centroid; each connected part of the graph gets its own root
    and is flipped as a whole if most of its normals then point towards the centroid.

    Parameters
    ----------
    points : (n, 3) float
    neighbours : int

    Returns
    -------
    (n, 3) float
    """
    count = len(points)
    k = min(neighbours, count - 1)
    if k < 3:
        raise GeometryError(f"too few points ({count}) to estimate normals")
    _, index = cKDTree(points).query(points, k=k + 1)
    local = points[index] - points[index].mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", local, local)
    _, vectors = np.linalg.eigh(covariance)
    normals = vectors[:, :, 0]
    rows = np.repeat(np.arange(count), k)
    cols = index[:, 1:].ravel()
    weights = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-6
    graph = sparse.coo_matrix((weights, (rows, cols)), shape=(count, count)).tocsr()
    graph = graph.maximum(graph.T)
    tree = sparse.csgraph.minimum_spanning_tree(graph)
    tree = tree + tree.T
    parts, labels = sparse.csgraph.connected_components(tree, directed=False)
    centroid = points.mean(axis=0)
    distance = np.linalg.norm(points - centroid, axis=1)
    for part in range(parts):
        members = np.flatnonzero(labels == part)
        root = members[np.argmax(distance[members])]
        if normals[root] @ (points[root] - centroid) < 0:
            normals[root] = -normals[root]
        order, predecessors = sparse.csgraph.breadth_first_order(
            tree, root, directed=False, return_predecessors=True
        )
        for node in order[1:]:
            parent = predecessors[node]
            if normals[node] @ normals[parent] < 0:
                normals[node] = -normals[node]
        # the root may be a stray point with an arbitrary normal: let the majority decide
        outward = np.einsum("ij,ij->i", normals[members], points[members] - centroid)
        if np.sum(np.sign(outward)) < 0:
            normals[members] = -normals[members]
    return normals


def _ground_cap(
    points: np.ndarray, normals: np.ndarray, plane: Plane, *, band_m: float, spacing_m: float
):
    """Close an object's underside on the ground plane.

    The lowest band of points is followed down to the plane along its tangent planes (a
    downward-facing wall continues inwards; a vertical wall goes straight down), giving the
    outline where the object meets the ground. Returns the points and normals of a cap filling
    that outline (sampled on a grid of ``spacing_m``) and a function giving the signed 2-D
    distance of (n, 3) points to the outline (positive outside), or None when the band is too
    small to outline.
    """
    heights = plane.height(points)
    in_band = heights < heights.min() + band_m
    low = points[in_band]
    if len(low) < 3:
        return np.zeros((0, 3)), np.zeros((0, 3)), None
    u = np.cross(plane.normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(u) < 0.1:
        u = np.cross(plane.normal, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(plane.normal, u)
    flat = np.column_stack([low @ u, low @ v])
    # follow each wall down its tangent plane to the ground (at most half-way to the centre)
    low_normals = normals[in_band]
    facing = low_normals @ plane.normal
    sideways = np.column_stack([low_normals @ u, low_normals @ v])
    slope = np.linalg.norm(sideways, axis=1)
    centre = flat.mean(axis=0)
    reach = 0.5 * np.linalg.norm(flat - centre, axis=1)
    inward = np.where(facing < 0, heights[in_band] * -facing / np.maximum(slope, 1e-9), 0.0)
    inward = np.minimum(inward, reach)
    flat = flat - sideways / np.maximum(slope, 1e-9)[:, None] * inward[:, None]
    try:
        hull = ConvexHull(flat)
    except QhullError:
        return np.zeros((0, 3)), np.zeros((0, 3)), None
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    gu, gv = np.meshgrid(
        np.arange(lo[0], hi[0] + spacing_m, spacing_m),
        np.arange(lo[1], hi[1] + spacing_m, spacing_m),
        indexing="ij",
    )
    grid = np.column_stack([gu.ravel(), gv.ravel()])
    inside = np.all(grid @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-12, axis=1)
    grid = np.concatenate([grid[inside], flat[hull.vertices]])
    cap = grid[:, :1] * u + grid[:, 1:] * v + plane.offset * plane.normal
    equations = hull.equations

    def outside(query: np.ndarray) -> np.ndarray:
        flat_query = np.column_stack([query @ u, query @ v])
        return np.max(flat_query @ equations[:, :2].T + equations[:, 2], axis=1)

    return cap, np.tile(-plane.normal, (len(cap), 1)), outside


def reconstruct_surface(
    points: np.ndarray,
    *,
    resolution: int = 64,
    normal_neighbours: int = 16,
    field_neighbours: int = 8,
    ground: Plane | None = None,
    ground_band_m: float = 0.0015,
    faces_target: int = 3000,
) -> trimesh.Trimesh:
    """Reconstruct a closed surface from the points of one object.

    Parameters
    ----------
    points : (n, 3) float
        Samples of one object's surface, metres.
    resolution : int
        Grid cells along the largest extent of the object.
    normal_neighbours, field_neighbours : int
        Neighbours used for the PCA normals and for averaging the signed distance.
    ground : Plane or None
        The removed ground plane; when given, the underside is closed on it and nothing below
        it is part of the object.
    ground_band_m : float
        Height of the lowest band of points whose outline closes the underside.
    faces_target : int
        The marching-cubes surface is decimated to about this many triangles (0: keep all).

    Returns
    -------
    trimesh.Trimesh
        The largest closed component of the marching-cubes surface, outward normals.
    """
    from skimage.measure import marching_cubes

    points = np.asarray(points, dtype=float)
    if len(points) < 20:
        raise GeometryError(f"too few points ({len(points)}) to reconstruct a surface")
    normals = estimate_normals(points, neighbours=normal_neighbours)
    extent = float(np.max(np.ptp(points, axis=0)))
    pitch = extent / resolution
    outline = None
    lowest = float(np.min(ground.height(points))) if ground is not None else np.inf
    if ground is not None and lowest < ground_band_m + 0.01:
        cap, cap_normals, outline = _ground_cap(
            points, normals, ground, band_m=ground_band_m, spacing_m=pitch
        )
        seen_points, seen_normals = points, normals
        points = np.concatenate([points, cap])
        normals = np.concatenate([normals, cap_normals])
    origin = points.min(axis=0) - 3 * pitch
    shape = np.ceil((points.max(axis=0) + 3 * pitch - origin) / pitch).astype(int) + 1
    axes = [origin[i] + pitch * np.arange(shape[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    distances, index = cKDTree(points).query(grid, k=field_neighbours)
    offsets = grid[:, None, :] - points[index]
    signed = np.einsum("gki,gki->gk", offsets, normals[index])
    weights = np.exp(-((distances / (2.0 * pitch + distances[:, :1])) ** 2))
    field = np.sum(weights * signed, axis=1) / np.sum(weights, axis=1)
    if ground is not None:
        heights = ground.height(grid)
        field = np.maximum(field, -heights)
        if outline is not None:
            # under the lowest seen points: inside the outline the cap closes the object;
            # outside it the walls continue along the tangent planes of the seen points only
            unseen = np.flatnonzero(heights < lowest + ground_band_m)
            beyond = unseen[outline(grid[unseen]) > 0]
            _, near = cKDTree(seen_points).query(grid[beyond], k=field_neighbours)
            walls = np.einsum(
                "gki,gki->gk", grid[beyond][:, None, :] - seen_points[near], seen_normals[near]
            ).mean(axis=1)
            field[beyond] = np.maximum(walls, -heights[beyond])
    # exact zeros on grid nodes make marching cubes emit degenerate, non-manifold pieces
    field[np.abs(field) < 1e-6 * pitch] = 1e-6 * pitch
    volume = field.reshape(shape)
    # the padding is outside by construction; force it so the surface is always closed
    volume[0, :, :] = volume[-1, :, :] = pitch
    volume[:, 0, :] = volume[:, -1, :] = pitch
    volume[:, :, 0] = volume[:, :, -1] = pitch
    if volume.min() >= 0:
        raise GeometryError("reconstruction found no inside (inconsistent normals)")
    vertices, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(pitch,) * 3)
    mesh = trimesh.Trimesh(vertices + origin, faces, process=True)
    parts = mesh.split(only_watertight=False)
    best = max(parts, key=lambda part: len(part.faces))
    if not best.is_watertight:
        raise GeometryError("reconstruction produced no closed surface")
    trimesh.repair.fix_normals(best)
    if faces_target and len(best.faces) > faces_target:
        best = simplify_closed(best, faces_target)
    return best


def simplify_closed(mesh: trimesh.Trimesh, faces: int, *, tolerance: float = 0.01):
    """Quadric decimation of a closed mesh to about ``faces`` triangles (fast-simplification),
    kept only if it stays closed and within ``tolerance`` of the volume; else ``mesh``."""
    if faces >= len(mesh.faces):
        return mesh
    simplified = mesh.simplify_quadric_decimation(face_count=faces)
    simplified.merge_vertices()
    if (
        simplified.is_watertight
        and simplified.is_winding_consistent
        and abs(simplified.volume / mesh.volume - 1.0) <= tolerance
    ):
        return simplified
    return mesh
