"""Point-cloud stages: RANSAC ground plane, clustering, surface reconstruction."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.geometry import pointcloud as pc


def _sphere_points(rng, count, radius=0.05, centre=(0, 0, 0), noise=0.0003):
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    points, _ = trimesh.sample.sample_surface(sphere, count, seed=rng)
    return points + np.asarray(centre) + rng.normal(scale=noise, size=points.shape)


def test_ransac_finds_a_tilted_ground_plane():
    rng = np.random.default_rng(0)
    normal = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    u = np.cross(normal, [1, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    plane = rng.uniform(-1, 1, (4000, 2)) @ np.stack([u, v]) + 0.3 * normal
    plane += rng.normal(scale=0.0005, size=plane.shape)
    blob = _sphere_points(rng, 2000, centre=0.3 * normal + 0.2 * normal)
    points = np.concatenate([plane, blob])
    found, inliers = pc.fit_plane_ransac(points, rng, threshold_m=0.002)
    assert abs(found.normal @ normal) > 0.9999
    assert found.normal @ normal > 0, "the normal points towards the objects"
    assert found.offset == pytest.approx(0.3, abs=0.001)
    assert inliers[:4000].mean() > 0.99 and inliers[4000:].mean() < 0.05


def test_clusters_separate_objects_and_are_ordered_by_size():
    rng = np.random.default_rng(1)
    a = _sphere_points(rng, 3000, centre=(0, 0, 0))
    b = _sphere_points(rng, 1000, centre=(0.2, 0, 0), radius=0.03)
    labels = pc.cluster_points(np.concatenate([b, a]), distance_m=0.01)
    assert set(labels[1000:]) == {0} and set(labels[:1000]) == {1}


def test_normals_are_outward_on_a_non_convex_shape():
    rng = np.random.default_rng(2)
    torus = trimesh.creation.torus(0.06, 0.025)
    points, faces = trimesh.sample.sample_surface(torus, 6000, seed=rng)
    normals = pc.estimate_normals(points)
    assert np.mean(np.einsum("ij,ij->i", normals, torus.face_normals[faces]) > 0.5) > 0.99


@pytest.mark.parametrize("shape", ["sphere", "torus"])
def test_reconstruction_is_closed_and_keeps_the_volume(shape):
    rng = np.random.default_rng(3)
    mesh = (
        trimesh.creation.icosphere(subdivisions=4, radius=0.05)
        if shape == "sphere"
        else trimesh.creation.torus(0.06, 0.025, major_sections=64, minor_sections=32)
    )
    points, _ = trimesh.sample.sample_surface(mesh, 15000, seed=rng)
    points += rng.normal(scale=0.0003, size=points.shape)
    surface = pc.reconstruct_surface(points)
    assert surface.is_watertight and surface.volume > 0
    assert surface.volume == pytest.approx(mesh.volume, rel=0.03)
    assert np.allclose(surface.center_mass, mesh.center_mass, atol=0.001)


def test_object_on_the_ground_is_closed_by_the_plane():
    rng = np.random.default_rng(4)
    box = trimesh.creation.box([0.1, 0.08, 0.03])
    box.apply_translation([0, 0, 0.015])
    points, _ = trimesh.sample.sample_surface(box, 8000, seed=rng)
    seen = points[points[:, 2] > 0.002]  # the scanner never sees the underside
    ground = pc.Plane(normal=np.array([0.0, 0.0, 1.0]), offset=0.0)
    surface = pc.reconstruct_surface(seen, ground=ground, ground_band_m=0.0015)
    assert surface.is_watertight
    assert surface.bounds[0, 2] == pytest.approx(0.0, abs=0.001)
    assert surface.volume == pytest.approx(box.volume, rel=0.05)


def test_downsample_and_outliers():
    rng = np.random.default_rng(5)
    points = _sphere_points(rng, 20000)
    down = pc.voxel_downsample(points, 0.004)
    assert 500 < len(down) < 5000
    noisy = np.concatenate([down, rng.uniform(-0.3, 0.3, (20, 3))])
    keep = pc.remove_outliers(noisy)
    assert not keep[-20:].any() and keep[:-20].mean() > 0.98
