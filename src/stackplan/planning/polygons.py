"""Small convex-polygon tools for support polygons (pure numpy, fast on a handful of corners).

Polygons are ``(k, 2)`` float arrays of corners in counter-clockwise order. A polygon of one or
two corners (a point or a segment of contact) is allowed: it has zero area and every point has
a non-positive margin in it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError


def convex_hull_2d(points: np.ndarray, *, tolerance_m: float = 1e-6) -> np.ndarray:
    """Counter-clockwise convex hull of planar points.

    Parameters
    ----------
    points : (n, 2) float
    tolerance_m : float
        Points closer than this are merged; a hull thinner than this is a segment.

    Returns
    -------
    (k, 2) float
        ``k >= 3`` corners, or the two ends of a segment, or a single point.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) == 0:
        raise ValueError("convex_hull_2d needs at least one point")
    if len(points) >= 3:
        try:
            hull = ConvexHull(points)
            corners = points[hull.vertices]  # counter-clockwise for 2-D input
            if polygon_area(corners) > tolerance_m**2:
                return corners
        except QhullError:
            pass
    # degenerate: a segment along the main direction, or one point
    centre = points.mean(axis=0)
    spread = points - centre
    if float(np.abs(spread).max(initial=0.0)) <= tolerance_m:
        return centre[None, :]
    direction = np.linalg.svd(spread, full_matrices=False)[2][0]
    along = spread @ direction
    return np.array([points[np.argmin(along)], points[np.argmax(along)]])


def next_corners(values: np.ndarray) -> np.ndarray:
    """Each corner's successor counter-clockwise, the last's the first: ``values`` (k, ...)
    rolled back by one along its first axis (``np.roll(values, -1, axis=0)``, without its
    overhead, which the many small polygons of a search feel)."""
    return np.concatenate([values[1:], values[:1]])


def polygon_area(polygon: np.ndarray) -> float:
    """Area of a simple polygon (shoelace formula); 0 for a point or a segment."""
    polygon = np.asarray(polygon, dtype=float)
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return float(0.5 * abs(np.dot(x, next_corners(y)) - np.dot(y, next_corners(x))))


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from ``point`` (2,) to segments ``a[i]``-``b[i]`` (m, 2)."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.where(length2 > 0, np.einsum("ij,ij->i", point - a, ab) / np.maximum(length2, 1e-30), 0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.linalg.norm(point - closest, axis=1)


def signed_margin(point: np.ndarray, polygon: np.ndarray) -> float:
    """Distance from ``point`` to the edge of a convex ``polygon``: positive inside.

    Parameters
    ----------
    point : (2,) float
    polygon : (k, 2) float
        Counter-clockwise convex polygon (``k`` may be 1 or 2: always non-positive then; 0:
        ``-inf``, no support at all).

    Returns
    -------
    float
        Metres; the largest push of the point that keeps it inside, or minus its distance to
        the polygon when outside.
    """
    point = np.asarray(point, dtype=float).reshape(2)
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(polygon) == 0:
        return -np.inf
    if len(polygon) == 1:
        return -float(np.linalg.norm(point - polygon[0]))
    a = polygon
    b = next_corners(polygon)
    if len(polygon) == 2:
        return -float(_segment_distance(point, a[:1], b[:1])[0])
    edge = b - a
    # outward normal of a counter-clockwise edge (dx, dy) is (dy, -dx)
    normal = np.column_stack([edge[:, 1], -edge[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    outside = np.einsum("ij,ij->i", point - a, normal)
    if np.all(outside <= 0.0):
        return float(-outside.max())
    return -float(_segment_distance(point, a, b).min())


def chebyshev_centre(polygon: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the largest circle inside a convex polygon.

    The point that can move furthest in any direction before leaving the polygon: where a
    centre of mass is safest. For a point or a segment returns its centre and radius 0.

    Returns
    -------
    centre : (2,) float
    radius : float
    """
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(polygon) < 3:
        return polygon.mean(axis=0), 0.0
    edge = next_corners(polygon) - polygon
    normal = np.column_stack([edge[:, 1], -edge[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    offset = np.einsum("ij,ij->i", normal, polygon)
    # maximise r subject to n_i . c + r <= o_i
    result = linprog(
        c=[0.0, 0.0, -1.0],
        A_ub=np.column_stack([normal, np.ones(len(normal))]),
        b_ub=offset,
        bounds=[(None, None), (None, None), (0.0, None)],
        method="highs",
    )
    if not result.success:
        return polygon.mean(axis=0), 0.0
    centre, radius = np.asarray(result.x[:2]), float(result.x[2])
    # the largest circle is often not unique (any point of a rectangle's middle segment):
    # prefer the area centroid when it is as good
    centroid = polygon_centroid(polygon)
    if signed_margin(centroid, polygon) >= radius - 1e-9:
        return centroid, radius
    return centre, radius


def polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    """(2,) float: area centroid of a simple polygon (mean of the corners if degenerate)."""
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(polygon) < 3:
        return polygon.mean(axis=0)
    x, y = polygon[:, 0], polygon[:, 1]
    xn, yn = next_corners(x), next_corners(y)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-15:
        return polygon.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)
