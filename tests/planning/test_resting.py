"""Stable resting poses, on shapes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.geometry.massprops import principal_frame
from stackplan.planning.polygons import convex_hull_2d, signed_margin
from stackplan.planning.resting import RestingParams, resting_poses, stable_faces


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
    assert [p.com_height_m for p in poses] == sorted(p.com_height_m for p in poses)
    assert sum(p.probability for p in poses) == pytest.approx(1.0)


def test_resting_rotation_puts_the_base_down():
    box = _object_frame(trimesh.creation.box([0.2, 0.1, 0.05]))
    for pose in resting_poses(box):
        rested = pose.rotation.apply(box.vertices)
        assert rested[:, 2].min() == pytest.approx(-pose.com_height_m, abs=1e-9)


def test_wedge_rests_only_on_faces():
    wedge = _object_frame(_wedge())
    poses = resting_poses(wedge)
    normals = set()
    for pose in poses:
        # the base is a face of the wedge: at least three corners on the plane, and the
        # centre of mass (the origin) is over it
        rested = pose.rotation.apply(wedge.vertices)
        on_plane = rested[rested[:, 2] <= rested[:, 2].min() + 1e-6]
        assert len(on_plane) >= 3
        assert signed_margin(np.zeros(2), convex_hull_2d(on_plane[:, :2])) > 0
        normals.add(tuple(np.round(pose.rotation.inv().apply([0, 0, -1]), 3)))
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


def test_parameters_are_checked():
    with pytest.raises(ParameterError, match="max_poses"):
        RestingParams(max_poses=0)
    with pytest.raises(ParameterError, match="min_probability"):
        RestingParams(min_probability=1.0)
