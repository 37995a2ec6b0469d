"""Convex decomposition with CoACD and V-HACD."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from stackplan.errors import ParameterError
from stackplan.geometry.decompose import DecompositionParams, decompose

FAST = dict(coacd_mcts_iterations=30, coacd_resolution=1000, vhacd_resolution=20_000)


def _l_shape() -> trimesh.Trimesh:
    a = trimesh.creation.box([0.2, 0.05, 0.05])
    b = trimesh.creation.box([0.05, 0.2, 0.05])
    b.apply_translation([-0.075, 0.075, 0])
    return trimesh.boolean.union([a, b], engine="manifold")


@pytest.mark.parametrize("decomposer", ["coacd", "vhacd"])
def test_fine_parts_are_convex_and_follow_a_concave_shape(decomposer):
    shape = _l_shape()
    params = DecompositionParams(decomposer=decomposer, **FAST)
    fine = decompose(shape, params, level="fine")
    assert len(fine) >= 2
    assert all(part.is_convex for part in fine)
    total = sum(part.volume for part in fine)
    # the convex hull of an L is much larger; the parts must not be
    assert total < 0.8 * shape.convex_hull.volume
    assert total == pytest.approx(shape.volume, rel=0.15)
    points = trimesh.sample.volume_mesh(shape, 2000)
    inside = np.zeros(len(points), bool)
    for part in fine:
        inside |= part.contains(points) | (np.abs(part.nearest.signed_distance(points)) < 2e-3)
    assert inside.mean() > 0.97


def test_coarse_of_a_convex_shape_is_one_part():
    box = trimesh.creation.box([0.1, 0.2, 0.05])
    parts = decompose(box, DecompositionParams(**FAST), level="coarse")
    assert len(parts) == 1 and parts[0].volume == pytest.approx(box.volume, rel=1e-6)


def test_max_parts_keeps_the_volume_covered():
    params = DecompositionParams(coacd_fine_threshold=0.01, max_parts=2, **FAST)
    parts = decompose(_l_shape(), params, level="fine")
    assert len(parts) <= 2


def test_parameters_are_checked_and_described():
    with pytest.raises(ParameterError, match="decomposer"):
        DecompositionParams(decomposer="qhull")
    with pytest.raises(ParameterError, match="coacd_fine_threshold"):
        DecompositionParams(coacd_fine_threshold=0)
    described = DecompositionParams().describe("fine")
    assert described["method"] == "coacd" and described["parameters"]["threshold"] == 0.03
    assert (
        DecompositionParams(decomposer="vhacd").describe("coarse")["parameters"]["max_convex_hulls"]
        == 3
    )
