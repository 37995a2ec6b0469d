"""Height maps and the sliding-maximum placement, on boxes and planes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.geometry import heightmap
from stackplan.planning.statics import rest

CELL = 0.003


def _box_points(extents, *, transform=None) -> np.ndarray:
    box = trimesh.creation.box(extents=extents)
    if transform is not None:
        box.apply_transform(transform)
    return heightmap.surface_points(box, spacing_m=CELL / 2)


def test_rasterize_keeps_the_highest_and_the_lowest_point_per_cell():
    points = np.array([[0.001, 0.001, 0.5], [0.002, 0.002, 0.7], [0.004, 0.001, 0.1]])
    top = heightmap.rasterize(points, cell_m=CELL, upward=True)
    bottom = heightmap.rasterize(points, cell_m=CELL, upward=False)
    assert top.shape == (2, 1)
    assert top.z[0, 0] == pytest.approx(0.7) and bottom.z[0, 0] == pytest.approx(0.5)
    assert top.z[1, 0] == pytest.approx(0.1)


def _plain_raster(points, origin_xy, shape, upward):
    """The plain reference: each point's cell worked out one at a time (no hole filling)."""
    grid = np.full(shape, np.nan)
    for x, y, z in points:
        i, j = int(np.floor((x - origin_xy[0]) / CELL)), int(np.floor((y - origin_xy[1]) / CELL))
        if 0 <= i < shape[0] and 0 <= j < shape[1]:
            old = grid[i, j]
            grid[i, j] = z if np.isnan(old) else (max(old, z) if upward else min(old, z))
    return grid


@pytest.mark.parametrize("upward", [True, False])
def test_rasterize_matches_a_plain_loop_on_either_memory_layout(upward):
    rng = np.random.default_rng(5)
    points = rng.normal(scale=0.01, size=(400, 3))
    origin, shape = np.array([-0.012, -0.009]), (7, 6)  # a grid that the points overflow
    own = heightmap.rasterize(points, cell_m=CELL, upward=upward)
    for layout in (np.ascontiguousarray(points), np.asfortranarray(points)):
        given = heightmap.rasterize(
            layout, cell_m=CELL, upward=upward, origin_xy=origin, shape=shape
        )
        reference = _plain_raster(points, origin, shape, upward)
        unfilled = np.isfinite(reference)  # cells that hole filling leaves as they are
        assert np.array_equal(given.z[unfilled], reference[unfilled])
        again = heightmap.rasterize(layout, cell_m=CELL, upward=upward)
        assert np.array_equal(again.z, own.z, equal_nan=True)
        assert np.array_equal(again.origin_xy, own.origin_xy)


def test_a_box_lowered_on_a_box_lands_face_to_face_at_the_right_height():
    lower = _box_points(
        [0.2, 0.2, 0.1], transform=trimesh.transformations.translation_matrix([0, 0, 0.05])
    )
    terrain = heightmap.rasterize(lower, cell_m=CELL, upward=True)
    upper = _box_points([0.1, 0.1, 0.06])  # centre of mass at its centre
    under = heightmap.underside(upper, cell_m=CELL)
    offset = heightmap.cell_offset(terrain, under, np.array([0.0, 0.0]))
    z = heightmap.contact_heights(terrain, under, offset[None])[0]
    assert z == pytest.approx(0.1 + 0.03, abs=1e-6)  # top of the lower box + half the upper
    gap = heightmap.gaps(terrain, under, offset, z)
    # face to face: every underside cell touches, but the rim's, which hold side points only
    assert np.nanmax(gap[1:-1, 1:-1]) < 1e-6
    # beside the lower box, it drops to the ground
    far = heightmap.cell_offset(terrain, under, np.array([0.153, 0.0]))
    assert heightmap.contact_heights(terrain, under, far[None])[0] == pytest.approx(0.03, abs=1e-6)


def test_the_sliding_maximum_matches_a_plain_loop():
    rng = np.random.default_rng(0)
    terrain = heightmap.HeightMap(np.zeros(2), CELL, rng.uniform(0, 0.05, size=(12, 10)))
    under = heightmap.HeightMap(
        np.array([-0.006, -0.003]), CELL, -rng.uniform(0, 0.02, size=(4, 3))
    )
    under.z[1, 1] = np.nan
    offsets = np.array([[0, 0], [3, 2], [8, 7], [-2, -1]])
    fast = heightmap.contact_heights(terrain, under, offsets)
    padded = np.pad(terrain.z, ((4, 4), (3, 3)))
    for (i, j), value in zip(offsets, fast, strict=True):
        window = padded[i + 4 : i + 8, j + 3 : j + 6]
        assert value == pytest.approx(np.nanmax(window - under.z))


@pytest.mark.parametrize("slope_deg", [5.0, 10.0])
def test_a_stone_on_a_tilted_plane_rests_at_the_plane_tilt(slope_deg):
    slope = np.radians(slope_deg)
    xs = np.arange(-0.3, 0.3, CELL / 2)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    plane = np.column_stack([gx.ravel(), gy.ravel(), 0.2 + np.tan(slope) * gx.ravel()])
    terrain = heightmap.rasterize(plane, cell_m=CELL, upward=True)
    stone = _box_points([0.12, 0.08, 0.04])
    under = heightmap.underside(stone, cell_m=CELL)
    offset = heightmap.cell_offset(terrain, under, np.zeros(2))
    z = heightmap.contact_heights(terrain, under, offset[None])[0]
    gap = heightmap.gaps(terrain, under, offset, z)
    xs_c, ys_c = under.centres()
    xy = np.stack(np.meshgrid(xs_c, ys_c, indexing="ij"), axis=-1).reshape(-1, 2)
    settled = rest(gap.ravel(), xy, max_tilt_rad=np.radians(20), contact_tol_m=0.001)
    assert settled is not None
    tilt = np.degrees(settled.rotation.magnitude())
    assert tilt == pytest.approx(slope_deg, abs=1.0)
    # it turned about y, lowering its +x end... no: raising it onto the rising plane
    axis = settled.rotation.as_rotvec() / settled.rotation.magnitude()
    assert abs(axis[1]) > 0.95
    tilted = Rotation.from_rotvec([0, -slope, 0])  # a box lying on the slope
    assert (settled.rotation * tilted.inv()).magnitude() < np.radians(1.0)
    assert len(settled.contacts) > 20  # it lies on its face, not on a corner


def test_the_union_of_two_parts_keeps_their_outer_surface_only():
    left = trimesh.creation.box([0.1, 0.1, 0.1])
    left.apply_translation([-0.05, 0, 0])
    right = trimesh.creation.box([0.1, 0.1, 0.1])
    right.apply_translation([0.05, 0, 0])
    points = heightmap.union_surface_points([left, right], spacing_m=CELL)
    # the face the two parts share (x = 0) is inside the union: no point on it but its rim
    on_shared = (
        (np.abs(points[:, 0]) < 1e-9)
        & (np.abs(points[:, 1]) < 0.049)
        & (np.abs(points[:, 2]) < 0.049)
    )
    assert not on_shared.any()
    # the union's top is covered as one 20 x 10 cm face
    top = heightmap.rasterize(points, cell_m=CELL, upward=True)
    assert top.shape[0] >= 2 * top.shape[1] - 1
    assert np.nanmin(top.z[1:-1, 1:-1]) == pytest.approx(0.05)


def test_parts_apart_keep_every_surface_point():
    near = trimesh.creation.box([0.1, 0.1, 0.1])
    far = trimesh.creation.box([0.1, 0.1, 0.1])
    far.apply_translation([0.3, 0, 0])  # nothing of it near the first box
    every = [heightmap.surface_points(part, spacing_m=CELL) for part in (near, far)]
    points = heightmap.union_surface_points([near, far], spacing_m=CELL)
    assert len(points) == sum(len(p) for p in every)
