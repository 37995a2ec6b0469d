"""Splitting mesh scenes: components and the ground."""

from __future__ import annotations

import numpy as np
import trimesh

from stackplan.geometry.rocks import make_scene
from stackplan.geometry.split import ground_component, split_components


def test_components_come_back_in_scene_order():
    a = trimesh.creation.box([0.1, 0.1, 0.1])
    b = trimesh.creation.icosphere(radius=0.05)
    b.apply_translation([1, 0, 0])
    parts = split_components(trimesh.util.concatenate([a, b]))
    assert len(parts) == 2
    assert np.allclose(parts[0].volume, a.volume) and np.allclose(parts[1].volume, b.volume)


def test_ground_slab_is_found_even_under_one_rock():
    for count in (1, 6):
        scene = make_scene(np.random.default_rng(count), count=count, ground=True)
        parts = split_components(scene.mesh())
        index = ground_component(parts)
        assert index is not None
        assert np.allclose(parts[index].bounds, scene.ground.bounds)


def test_open_ground_plane_is_found_and_rocks_alone_have_none():
    scene = make_scene(np.random.default_rng(3), count=4)
    parts = split_components(scene.mesh())
    assert ground_component(parts) is None, "a slab rock is not the ground"
    plane = trimesh.Trimesh(
        [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], [[0, 1, 2], [0, 2, 3]]
    )
    parts = split_components(trimesh.util.concatenate([*scene.rocks, plane]))
    assert ground_component(parts) == len(parts) - 1
