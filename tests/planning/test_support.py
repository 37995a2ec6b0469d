"""The polygon of support: hull, area, centroid, bounds and margin of contact points."""

from __future__ import annotations

import numpy as np
import pytest

from stackplan.errors import ParameterError
from stackplan.planning.support import SupportPolygon


def test_hull_of_a_square_with_inner_points():
    rng = np.random.default_rng(0)
    corners = np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]], dtype=float)
    inner = rng.uniform(0.01, 0.09, size=(20, 2))
    points = np.vstack([inner, corners])
    support = SupportPolygon.from_points(np.column_stack([points, rng.normal(size=len(points))]))
    assert len(support.vertices_xy) == 4
    assert support.area_m2 == pytest.approx(0.01)
    assert support.centroid_xy == pytest.approx([0.05, 0.05])
    assert np.allclose(support.bounds_xy, [[0, 0], [0.1, 0.1]])
    assert support.margin_m([0.05, 0.05]) == pytest.approx(0.05)
    assert support.margin_m([0.12, 0.05]) == pytest.approx(-0.02)
    assert support.within_bounds([0.1, 0.0]) and not support.within_bounds([0.1001, 0.05])
    assert support.within_bounds([0.1001, 0.05], tolerance_m=0.001)


def test_centroid_is_the_area_centroid_not_the_mean_of_points():
    # many contact points crowd one corner of a triangle; the centroid stays the triangle's
    crowd = np.array([[0.001 * i, 0.0] for i in range(10)])
    triangle = np.array([[0, 0], [0.3, 0], [0, 0.3]], dtype=float)
    support = SupportPolygon.from_points(np.vstack([crowd, triangle]))
    assert support.centroid_xy == pytest.approx([0.1, 0.1])


def test_degenerate_supports():
    segment = SupportPolygon.from_points([[0, 0], [0.05, 0.05], [0.1, 0.1]])
    assert len(segment.vertices_xy) == 2 and segment.area_m2 == 0.0
    assert segment.centroid_xy == pytest.approx([0.05, 0.05])
    assert segment.margin_m([0.05, 0.05]) == pytest.approx(0.0)
    point = SupportPolygon.from_points([[0.02, 0.03], [0.02, 0.03]])
    assert point.area_m2 == 0.0 and point.centroid_xy == pytest.approx([0.02, 0.03])
    assert point.within_bounds([0.02, 0.03]) and not point.within_bounds([0.02, 0.0301])
    empty = SupportPolygon.from_points(np.zeros((0, 3)))
    assert empty.is_empty and empty.area_m2 == 0.0 and not empty.within_bounds([0, 0])
    assert empty.margin_m([0, 0]) == -np.inf
    with pytest.raises(ParameterError, match="an empty support polygon has no centroid"):
        _ = empty.centroid_xy


def test_round_trip_through_a_dict():
    support = SupportPolygon.from_points([[0, 0], [0.2, 0], [0.1, 0.15]])
    again = SupportPolygon.from_dict(support.to_dict())
    assert np.array_equal(again.vertices_xy, support.vertices_xy)
    assert support.to_dict()["area_m2"] == pytest.approx(0.015)
    with pytest.raises(ParameterError, match="needs 'vertices_xy'"):
        SupportPolygon.from_dict({})
    with pytest.raises(ParameterError, match="must be finite"):
        SupportPolygon([[0.0, np.nan]])
