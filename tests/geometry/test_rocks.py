"""Synthetic rocks and scans."""

from __future__ import annotations

import numpy as np
import pytest

from stackplan.errors import ParameterError
from stackplan.geometry.rocks import (
    ROCK_KINDS,
    RockParams,
    SceneParams,
    make_rock,
    make_scene,
    sample_scan,
    scene_file_bytes,
)


@pytest.mark.parametrize("kind", ROCK_KINDS)
def test_rocks_are_closed_non_convex_and_sized(kind):
    rng = np.random.default_rng(11)
    for size in (0.05, 0.3):
        rock = make_rock(rng, kind=kind, size_m=size)
        assert rock.is_watertight and rock.is_winding_consistent and rock.volume > 0
        assert np.max(rock.extents) == pytest.approx(size)
        convexity = rock.volume / rock.convex_hull.volume
        assert convexity < 0.998, "a rock must have concavities"
        # broken rock: at least one flat fracture face of 5 % of the surface or more
        assert rock.facets_area.max() > 0.05 * rock.area
        # stackable stones, not needles: smallest extent at least a fifth of the largest
        assert np.min(rock.extents) > 0.2 * np.max(rock.extents)


def test_without_fractures_a_boulder_has_no_flat_face():
    rng = np.random.default_rng(11)
    smooth = make_rock(rng, kind="boulder", size_m=0.1, params=RockParams(fractures=0))
    assert smooth.facets_area.max(initial=0.0) < 0.01 * smooth.area


def test_slabs_split_along_two_nearly_parallel_bedding_planes():
    rng = np.random.default_rng(4)
    for _ in range(4):
        slab = make_rock(rng, kind="slab", size_m=0.1, params=RockParams(fractures=0))
        order = np.argsort(slab.facets_area)[::-1][:2]
        normals = slab.facets_normal[order]
        # opposite faces within 2 x 6 degrees of anti-parallel
        assert normals[0] @ normals[1] < -np.cos(np.radians(12.5))


def test_kinds_differ_in_shape():
    rng = np.random.default_rng(2)
    flat = [make_rock(rng, kind="slab", size_m=0.1) for _ in range(5)]
    round_ = [make_rock(rng, kind="boulder", size_m=0.1) for _ in range(5)]
    thin = np.mean([np.min(r.extents) / np.max(r.extents) for r in flat])
    thick = np.mean([np.min(r.extents) / np.max(r.extents) for r in round_])
    assert thin < 0.45 < thick


def test_scene_rocks_lie_apart_on_the_ground():
    scene = make_scene(np.random.default_rng(5), count=12, ground=True)
    assert len(scene.rocks) == 12
    for rock in scene.rocks:
        assert rock.bounds[0, 2] == pytest.approx(0.0, abs=1e-12)
        assert 0.05 - 1e-9 <= np.max(rock.extents) <= 0.30 + 1e-9
    boxes = np.array([r.bounds for r in scene.rocks])
    for i in range(len(boxes)):
        for j in range(i):
            gap = np.max(
                np.maximum(boxes[j, 0, :2] - boxes[i, 1, :2], boxes[i, 0, :2] - boxes[j, 1, :2])
            )
            centre_gap = np.linalg.norm(boxes[i].mean(axis=0)[:2] - boxes[j].mean(axis=0)[:2])
            assert gap > 0 or centre_gap > 0.03
    assert scene.ground is not None and scene.ground.bounds[1, 2] == pytest.approx(0.0)
    assert np.all(scene.ground.bounds[0, :2] < boxes[:, 0, :2].min(axis=0))


def test_scan_points_are_noisy_surface_samples():
    scene = make_scene(np.random.default_rng(1), count=3)
    cloud = sample_scan(scene, np.random.default_rng(1), points=5000, noise_m=0.001)
    assert cloud.shape == (5000, 3)
    distances = np.min(
        [np.abs(rock.nearest.signed_distance(cloud)) for rock in scene.rocks], axis=0
    )
    assert 0.0005 < np.median(distances) < 0.002


def test_scene_files_are_deterministic_and_record_the_seed():
    params = SceneParams(count=3, points=1000)
    first = scene_file_bytes(params, seed=4, suffix=".obj")
    assert first == scene_file_bytes(params, seed=4, suffix=".obj")
    assert first != scene_file_bytes(params, seed=5, suffix=".obj")
    assert b"seed=4" in first.splitlines()[0]
    assert b"\nf " not in first
    ply = scene_file_bytes(params, seed=4, suffix=".ply")
    assert ply.startswith(b"ply\n") and b"comment stackplan" in ply


def test_scene_kinds_are_chosen_and_cycled():
    text = scene_file_bytes(SceneParams(count=3, kinds="slab, angular"), seed=4, suffix=".obj")
    assert b"\n# kinds slab angular slab\n" in text
    default = scene_file_bytes(SceneParams(count=3), seed=4, suffix=".obj")
    assert b"\n# kinds slab boulder elongated\n" in default


def test_bad_scene_parameters():
    with pytest.raises(ParameterError, match="count"):
        SceneParams(count=0)
    for kinds in ("", "slab,needle", " , "):
        with pytest.raises(ParameterError, match="kinds must be"):
            SceneParams(kinds=kinds)
    with pytest.raises(ParameterError, match="kind"):
        make_rock(np.random.default_rng(0), kind="needle", size_m=0.1)
