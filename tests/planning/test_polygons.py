"""Convex-polygon helpers, against hand-computed answers."""

from __future__ import annotations

import numpy as np
import pytest

from stackplan.planning.polygons import (
    chebyshev_centre,
    convex_hull_2d,
    next_corners,
    polygon_area,
    signed_margin,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_hull_is_counter_clockwise_and_drops_inner_points():
    points = np.vstack([SQUARE[::-1], [[0.5, 0.5], [0.2, 0.7]]])
    hull = convex_hull_2d(points)
    assert len(hull) == 4
    assert polygon_area(hull) == pytest.approx(1.0)
    x, y = hull[:, 0], hull[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) > 0  # counter-clockwise


def test_degenerate_hulls_are_segments_and_points():
    segment = convex_hull_2d(np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]]))
    assert len(segment) == 2 and polygon_area(segment) == 0.0
    point = convex_hull_2d(np.array([[0.3, 0.3], [0.3, 0.3]]))
    assert point.shape == (1, 2)


@pytest.mark.parametrize(
    ("point", "expected"),
    [((0.5, 0.5), 0.5), ((0.5, 0.1), 0.1), ((1.5, 0.5), -0.5), ((2.0, 2.0), -np.sqrt(2.0))],
)
def test_signed_margin_is_the_distance_to_the_edge(point, expected):
    assert signed_margin(np.array(point), SQUARE) == pytest.approx(expected)


def test_margin_in_a_point_or_a_segment_is_never_positive():
    assert signed_margin(np.array([0.0, 0.0]), np.array([[0.0, 0.0]])) == 0.0
    segment = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert signed_margin(np.array([0.5, 0.0]), segment) == 0.0
    assert signed_margin(np.array([0.5, 0.2]), segment) == pytest.approx(-0.2)
    assert signed_margin(np.array([0.5, 0.2]), np.zeros((0, 2))) == -np.inf


def test_chebyshev_centre_of_a_rectangle():
    rectangle = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]])
    centre, radius = chebyshev_centre(rectangle)
    assert radius == pytest.approx(1.0)
    assert centre[1] == pytest.approx(1.0)
    assert 1.0 - 1e-9 <= centre[0] <= 3.0 + 1e-9


def test_next_corners_is_the_polygon_rolled_back_by_one():
    corners = np.arange(10.0).reshape(5, 2)
    assert np.array_equal(next_corners(corners), np.roll(corners, -1, axis=0))
    assert np.array_equal(next_corners(corners[:, 1]), np.roll(corners[:, 1], -1))
    assert np.array_equal(next_corners(corners[:1]), corners[:1])
