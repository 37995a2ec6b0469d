"""The polygon of support: the convex hull of contact points projected onto the x-y plane.

The paper (section 4.2.4) approximates the polygon of support of an object by projecting its
contact points into x and y; its area rewards a placement, its geometric centroid is where the
next object is dropped and its x-y bounds are what the next object's centre of mass must not
leave. The hull, area and centroid come from shapely (GEOS); nothing here is hand-rolled.

A support can be degenerate: one contact point (a point, zero area) or collinear points (a
segment, zero area). Its centroid and bounds are still defined; its area is 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from stackplan.errors import ParameterError


@dataclass(frozen=True)
class SupportPolygon:
    """Convex hull of support points in the x-y plane.

    Attributes
    ----------
    vertices_xy : (k, 2) float
        Hull corners, counter-clockwise, without repeating the first (``k`` is 1 for a point,
        2 for a segment, 0 for an empty support).
    """

    vertices_xy: np.ndarray

    def __post_init__(self) -> None:
        vertices = np.asarray(self.vertices_xy, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(vertices)):
            raise ParameterError("support polygon vertices must be finite")
        vertices.setflags(write=False)
        object.__setattr__(self, "vertices_xy", vertices)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_points(cls, points: np.ndarray) -> SupportPolygon:
        """Convex hull of points, projected to x-y.

        Parameters
        ----------
        points : (n, 2) or (n, 3) float
            Contact points (only x and y are used); ``n`` may be 0.
        """
        points = np.asarray(points, dtype=float)
        if points.size == 0:
            return cls(np.zeros((0, 2)))
        xy = points.reshape(len(points), -1)[:, :2]
        hull = shapely.MultiPoint(xy).convex_hull
        return cls(_corners(hull))

    @classmethod
    def rectangle(cls, low_xy: Sequence[float], high_xy: Sequence[float]) -> SupportPolygon:
        """The axis-aligned rectangle with corners ``low_xy`` and ``high_xy``."""
        (x0, y0), (x1, y1) = np.asarray(low_xy, float), np.asarray(high_xy, float)
        return cls(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))

    # -- geometry -------------------------------------------------------------------------
    @property
    def geometry(self) -> BaseGeometry:
        """The shapely geometry: a Polygon, LineString, Point or empty Polygon."""
        k = len(self.vertices_xy)
        if k == 0:
            return shapely.Polygon()
        if k == 1:
            return shapely.Point(self.vertices_xy[0])
        if k == 2:
            return shapely.LineString(self.vertices_xy)
        return shapely.Polygon(self.vertices_xy)

    @property
    def is_empty(self) -> bool:
        return len(self.vertices_xy) == 0

    @property
    def area_m2(self) -> float:
        return float(self.geometry.area)

    @property
    def centroid_xy(self) -> np.ndarray:
        """(2,) float: the geometric centroid (of the area; of the segment or point if degenerate).

        An empty support has no centroid: :class:`ParameterError`.
        """
        if self.is_empty:
            raise ParameterError("an empty support polygon has no centroid")
        centroid = self.geometry.centroid
        return np.array([centroid.x, centroid.y])

    @property
    def bounds_xy(self) -> np.ndarray:
        """(2, 2) float: ``[[x_min, y_min], [x_max, y_max]]``."""
        if self.is_empty:
            raise ParameterError("an empty support polygon has no bounds")
        return np.array([self.vertices_xy.min(axis=0), self.vertices_xy.max(axis=0)])

    def within_bounds(self, point_xy: Sequence[float], *, tolerance_m: float = 0.0) -> bool:
        """Whether ``point_xy`` lies inside the x-y bounds, grown by ``tolerance_m``."""
        if self.is_empty:
            return False
        low, high = self.bounds_xy
        x, y = float(point_xy[0]), float(point_xy[1])
        return bool(
            low[0] - tolerance_m <= x <= high[0] + tolerance_m
            and low[1] - tolerance_m <= y <= high[1] + tolerance_m
        )

    def margin_m(self, point_xy: Sequence[float]) -> float:
        """Signed distance from ``point_xy`` to the polygon's boundary: positive inside.

        For a degenerate support (point or segment) this is minus the distance to it, so never
        positive. An empty support gives ``-inf``.
        """
        if self.is_empty:
            return -np.inf
        geometry = self.geometry
        point = shapely.Point(float(point_xy[0]), float(point_xy[1]))
        if isinstance(geometry, shapely.Polygon):
            distance = float(geometry.exterior.distance(point))
            return distance if geometry.contains(point) else -distance
        return -float(geometry.distance(point))

    # -- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "vertices_xy": [[float(x), float(y)] for x, y in self.vertices_xy],
            "area_m2": self.area_m2,
        }
        if not self.is_empty:
            out["centroid_xy"] = [float(v) for v in self.centroid_xy]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SupportPolygon:
        if "vertices_xy" not in data:
            raise ParameterError("a support polygon needs 'vertices_xy'")
        return cls(np.asarray(data["vertices_xy"], dtype=float).reshape(-1, 2))


def _corners(hull: BaseGeometry) -> np.ndarray:
    """(k, 2) corners of a convex hull geometry, counter-clockwise, first not repeated."""
    if hull.is_empty:
        return np.zeros((0, 2))
    if isinstance(hull, shapely.Point):
        return np.array([[hull.x, hull.y]])
    if isinstance(hull, shapely.LineString):
        return np.asarray(hull.coords, dtype=float)[[0, -1]]
    oriented = shapely.geometry.polygon.orient(hull, sign=1.0)
    return np.asarray(oriented.exterior.coords, dtype=float)[:-1]
