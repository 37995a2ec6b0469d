"""Mass properties, the object frame, repairs and the open-mesh fallback."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import GeometryError
from stackplan.geometry.massprops import close_mesh, principal_frame


def test_box_frame_and_inertia_are_analytic():
    box = trimesh.creation.box([0.3, 0.2, 0.1])
    box.apply_transform(trimesh.transformations.random_rotation_matrix(seed=0))
    box.apply_translation([1.0, -2.0, 0.5])
    moved, props = principal_frame(box, 2000.0)
    mass = 0.3 * 0.2 * 0.1 * 2000.0
    expected = mass / 12 * np.array([0.2**2 + 0.1**2, 0.3**2 + 0.1**2, 0.3**2 + 0.2**2])
    assert props.mass_kg == pytest.approx(mass)
    assert np.allclose(np.sort(props.inertia_diagonal_kg_m2), np.sort(expected))
    assert np.allclose(props.center_of_mass_m, [1.0, -2.0, 0.5])
    assert np.allclose(moved.center_mass, 0, atol=1e-12)
    back = moved.copy()
    back.apply_transform(props.scan_from_object)
    assert np.allclose(back.vertices, box.vertices)


def test_closed_mesh_is_kept_and_inverted_mesh_fixed():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    _, method, notes = close_mesh(sphere)
    assert method == "closed-mesh" and not notes
    inverted = trimesh.Trimesh(sphere.vertices, sphere.faces[:, ::-1])
    fixed, method, _ = close_mesh(inverted)
    assert method == "closed-mesh" and fixed.volume == pytest.approx(sphere.volume)


def test_small_hole_is_filled():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    holed = trimesh.Trimesh(box.vertices, box.faces[1:])
    closed, method, notes = close_mesh(holed)
    assert method == "closed-mesh (holes filled)" and notes
    assert closed.volume == pytest.approx(0.001)


def test_open_mesh_falls_back_to_a_reconstructed_closed_surface():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    # cut a cap off: a large hole that fill_holes cannot close with one polygon fan
    keep = sphere.triangles_center[:, 2] < 0.035
    opened = trimesh.Trimesh(sphere.vertices, sphere.faces[keep])
    opened.remove_unreferenced_vertices()
    assert not opened.is_watertight
    closed, method, notes = close_mesh(opened, resolution=40)
    assert closed.is_watertight
    assert method == "reconstructed-surface (open mesh)"
    # the hole (a cap 1.5 cm high) is closed smoothly: between the cut sphere and the sphere
    assert 0.9 * sphere.volume < closed.volume < 1.02 * sphere.volume
    assert any("open" in n for n in notes)


def test_open_sheet_has_zero_volume():
    quad = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    with pytest.raises(GeometryError, match="obj_7: zero volume"):
        close_mesh(quad, name="obj_7")
    grid = trimesh.creation.box([0.1, 0.1, 0.0])
    with pytest.raises(GeometryError, match="zero volume"):
        close_mesh(grid)
