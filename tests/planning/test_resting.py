"""Stable resting poses and top patches, on shapes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import GeometryError, ParameterError
from stackplan.geometry.massprops import principal_frame
from stackplan.planning.resting import (
    RestingParams,
    flatness,
    resting_poses,
    stable_faces,
    top_patch,
)


def _object_frame(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    return principal_frame(mesh, 2650.0)[0]


def _wedge(size: float = 0.1) -> trimesh.Trimesh:
    """A right triangular prism: flat base, vertical back, 45-degree slope."""
    points = np.array(
        [[0, 0, 0], [size, 0, 0], [0, 0, size], [0, size, 0], [size, size, 0], [0, size, size]],
        dtype=float,
    )
    return trimesh.convex.convex_hull(points)


def test_box_rests_on_its_largest_faces_first():
    box = _object_frame(trimesh.creation.box([0.2, 0.1, 0.05]))
    poses = resting_poses(box)
    assert len(poses) == 6
    first = poses[0]
    assert first.com_height_m == pytest.approx(0.025, abs=1e-6)
    assert first.base.area_m2 == pytest.approx(0.02, rel=1e-6)
    assert first.base_margin_m == pytest.approx(0.05, abs=1e-6)
    assert first.top.area_m2 == pytest.approx(0.02, rel=1e-6)
    assert first.top.tilt_rad == pytest.approx(0.0, abs=1e-6)
    assert [p.com_height_m for p in poses] == sorted(p.com_height_m for p in poses)
    assert sum(p.probability for p in poses) == pytest.approx(1.0)


def test_resting_rotation_puts_the_base_down():
    box = _object_frame(trimesh.creation.box([0.2, 0.1, 0.05]))
    for pose in resting_poses(box):
        rested = pose.rotation.apply(box.vertices)
        assert rested[:, 2].min() == pytest.approx(-pose.com_height_m, abs=1e-9)
        assert np.ptp(rested[:, 2]) == pytest.approx(pose.height_m, abs=1e-9)


def test_wedge_rests_only_on_faces_and_its_slope_offers_no_top():
    wedge = _object_frame(_wedge())
    poses = resting_poses(wedge)
    normals = set()
    for pose in poses:
        # the base is a face of the wedge: at least three corners on the plane
        rested = pose.rotation.apply(wedge.vertices)
        on_plane = np.sum(rested[:, 2] <= rested[:, 2].min() + 1e-6)
        assert on_plane >= 3
        assert pose.base_margin_m > 0
        normals.add(tuple(np.round(pose.rotation.inv().apply([0, 0, -1]), 3)))
        if np.isclose(pose.base.area_m2, np.sqrt(2) * 0.01, rtol=1e-6):
            # lying on its slope, the wedge's top is an edge: nothing can rest there
            assert pose.top.area_m2 == 0.0
    assert len(normals) == len(poses) == 5


def test_stable_faces_agree_with_trimesh():
    for mesh in (
        _object_frame(_wedge()),
        _object_frame(trimesh.creation.box([0.2, 0.1, 0.05])),
        _object_frame(trimesh.creation.cylinder(radius=0.05, height=0.04, sections=12)),
    ):
        hull = mesh.convex_hull
        _, ours = stable_faces(hull)
        _, theirs = trimesh.poses.compute_stable_poses(hull, center_mass=np.zeros(3))
        np.testing.assert_allclose(np.sort(ours)[::-1][: len(theirs)], np.sort(theirs)[::-1])


def test_top_patch_of_a_pyramid_is_a_point():
    pyramid = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]], dtype=float)
    patch = top_patch(pyramid)
    assert patch.area_m2 == 0.0
    assert patch.height_m == pytest.approx(1.0)


def test_top_patch_prefers_the_level_face():
    # a box whose top is level, rotated 10 degrees: its top is tilted 10 degrees
    box = trimesh.creation.box([0.2, 0.2, 0.05])
    level = top_patch(box.vertices)
    box.apply_transform(trimesh.transformations.rotation_matrix(np.radians(10), [1, 0, 0]))
    tilted = top_patch(box.vertices)
    assert level.tilt_rad == pytest.approx(0.0, abs=1e-9)
    assert tilted.tilt_rad == pytest.approx(np.radians(10), abs=1e-6)
    assert level.area_m2 == pytest.approx(0.04)


def test_parameters_are_checked():
    with pytest.raises(ParameterError, match="max_poses"):
        RestingParams(max_poses=0)
    with pytest.raises(ParameterError, match="top_max_tilt_deg"):
        RestingParams(top_max_tilt_deg=95.0)


def test_free_poses_are_random_orientations_described_like_resting_poses():
    from stackplan.planning.resting import free_poses

    box = _object_frame(trimesh.creation.box([0.2, 0.1, 0.05]))
    first = free_poses(box, 3, rng=np.random.default_rng(4))
    again = free_poses(box, 3, rng=np.random.default_rng(4))
    assert [p.index for p in first] == [-1, -2, -3]
    assert all(p.probability == 0.0 for p in first)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.rotation_xyzw, b.rotation_xyzw)
    # a tilted box is not stable on a plane: its base is an edge or a corner
    assert all(p.base_margin_m <= 1e-9 for p in first)


def test_flatness_is_high_for_a_slab_low_for_a_ball_and_free_of_scale():
    box = _object_frame(trimesh.creation.box([0.2, 0.1, 0.05]))
    # lying flat: base and top each hold a circle of 5 cm; the volume's cube root is 10 cm
    assert flatness(resting_poses(box), box.volume) == pytest.approx(0.5, abs=1e-6)
    big = _object_frame(trimesh.creation.box([0.6, 0.3, 0.15]))
    assert flatness(resting_poses(big), big.volume) == pytest.approx(0.5, abs=1e-6)
    ball = _object_frame(trimesh.creation.icosphere(subdivisions=2, radius=0.05))
    assert flatness(resting_poses(ball), ball.volume) < 0.1
    with pytest.raises(GeometryError, match="positive volume"):
        flatness(resting_poses(box), 0.0)
