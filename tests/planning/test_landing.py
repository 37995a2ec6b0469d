"""Geometric predictions before physics: height maps, landing, tip tests, contact regions."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.physics import Pose
from stackplan.planning.convexparts import contact_region, convex_parts
from stackplan.planning.landing import (
    HeightMap,
    LayeredHeightMap,
    land,
    substack_tip_margins,
    surface_points,
    tip_margin,
    tower_heightmap,
)
from stackplan.planning.polygons import polygon_area


def _placed(mesh: trimesh.Trimesh, z: float):
    return convex_parts([mesh]).placed(Pose([0.0, 0.0, z], [0, 0, 0, 1]))


@pytest.fixture(scope="module")
def table():
    """Height map of a 24 x 24 x 4 cm box lying on the ground."""
    return tower_heightmap([_placed(trimesh.creation.box([0.24, 0.24, 0.04]), 0.02)])


@pytest.fixture(scope="module")
def dome():
    """Height map of a 5 cm radius ball lying on the ground."""
    return tower_heightmap([_placed(trimesh.creation.icosphere(4, 0.05), 0.05)])


def test_heightmap_of_a_box(table):
    heights, tower = table.sample(np.array([[0.0, 0.0], [0.11, -0.11], [0.3, 0.0]]))
    np.testing.assert_allclose(heights, [0.04, 0.04, 0.0], atol=1e-9)
    assert tower.tolist() == [True, True, False]
    ground, on_tower = HeightMap.ground().sample(np.zeros((3, 2)))
    assert not on_tower.any() and not ground.any()


def test_layered_heightmap_is_the_highest_layer(table, dome):
    layered = LayeredHeightMap((table, dome))
    heights, _ = layered.sample(np.array([[0.0, 0.0], [0.1, 0.1]]))
    assert heights[0] == pytest.approx(0.1, abs=1e-3)
    assert heights[1] == pytest.approx(0.04)


def test_landing_a_box_gives_its_footprint(table):
    box = surface_points(trimesh.creation.box([0.1, 0.08, 0.04]))
    centred, overhanging = land(box, np.array([[0.0, 0.0], [0.1, 0.0]]), table, band_m=0.002)
    assert centred.com_height_m == pytest.approx(0.06, abs=1e-6)
    assert polygon_area(centred.support_xy) == pytest.approx(0.008, rel=0.05)
    assert centred.margin_m == pytest.approx(0.04, abs=0.003)
    # 10 cm off centre, 3 cm of its 10 cm overhang the table's edge at 12 cm
    assert overhanging.margin_m == pytest.approx(0.02, abs=0.003)
    assert not centred.on_ground


def test_landing_beside_the_tower_is_on_the_ground(table):
    box = surface_points(trimesh.creation.box([0.1, 0.08, 0.04]))
    (beside,) = land(box, np.array([[0.2, 0.0]]), table, band_m=0.002)
    assert beside.on_ground


def test_tip_margin_is_the_distance_to_the_edge_on_a_flat_contact(table):
    box = surface_points(trimesh.creation.box([0.1, 0.08, 0.04]))
    # weakest direction: 4 cm to the long edges (less a second-order term)
    assert tip_margin(box, np.zeros(2), table) == pytest.approx(0.04, abs=0.002)
    assert tip_margin(box, np.array([0.1, 0.0]), table) == pytest.approx(0.02, abs=0.002)


@pytest.mark.parametrize(
    ("mesh", "stable"),
    [
        (trimesh.creation.box([0.1, 0.1, 0.24]), False),  # centre of mass 12 cm > radius 5 cm
        (trimesh.creation.icosphere(4, 0.04), False),  # a ball on a ball
        (trimesh.creation.box([0.2, 0.2, 0.01]), True),  # a thin slab: 5 mm < 5 cm
    ],
)
def test_tip_margin_sees_rolling_on_a_dome(dome, mesh, stable):
    margin = tip_margin(surface_points(mesh), np.zeros(2), dome)
    assert (margin > 0) == stable, margin


def test_a_load_off_centre_lowers_the_substack_margin(table):
    box = trimesh.creation.box([0.1, 0.08, 0.04])
    points = [surface_points(box)]
    xyz = np.array([[0.0, 0.0, 0.06]])
    free = substack_tip_margins(points, xyz, np.array([1.0]), [table])
    loaded = substack_tip_margins(
        points, xyz, np.array([1.0]), [table], load_kg=1.0, load_xyz=[0.03, 0.0, 0.12]
    )
    assert free[0] == pytest.approx(0.04, abs=0.002)
    # the pair's centre of mass is 1.5 cm off centre, 5 cm over the contact: 3.5 cm to the
    # near edge, less the second-order term h * tan(tip / 2) = 1.7 mm
    assert loaded[0] == pytest.approx(0.035 - 0.05 * np.tan(np.radians(2.0)), abs=0.001)


def test_contact_region_finds_the_corners_no_body_has():
    big = _placed(trimesh.creation.box([0.24, 0.24, 0.04]), 0.02)
    mid = convex_parts([trimesh.creation.box([0.16, 0.14, 0.04])]).placed(
        Pose([0.1, 0.0, 0.06], [0, 0, 0, 1])
    )
    region = contact_region(mid, big, band_m=0.001)
    # the overlap is x in [0.02, 0.12], y in [-0.07, 0.07]: its corners are edge crossings
    assert region[:, 0].min() == pytest.approx(0.02, abs=0.0025)
    assert region[:, 0].max() == pytest.approx(0.12, abs=0.0025)
    assert np.abs(region[:, 1]).max() == pytest.approx(0.07, abs=0.0025)
    on_ground = contact_region(big, None, band_m=0.001)
    assert np.abs(on_ground).max() == pytest.approx(0.12, abs=0.0025)
