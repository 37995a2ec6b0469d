"""Fast paths of the candidate search against the plain numpy they replace."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.assets import ObjectSet, load_object_set
from stackplan.errors import InputFileError
from stackplan.geometry import heightmap
from stackplan.planning.api import run_planner
from stackplan.planning.placement import (
    CELL_M,
    _surface_points,
    _tilts,
    _unique_rows,
    collision_parts,
    shape_of,
)


def test_unique_rows_are_numpys_unique_rows_in_its_order():
    rng = np.random.default_rng(3)
    for _ in range(50):
        cells = rng.integers(-40, 40, size=(int(rng.integers(1, 300)), 2))
        fast = _unique_rows(cells)
        assert fast.dtype == cells.dtype
        assert np.array_equal(fast, np.unique(cells, axis=0))


def test_the_rocking_tilts_are_made_once_and_are_the_turns_they_stand_for():
    turns = _tilts(0.1, 4)
    assert turns is _tilts(0.1, 4) and not turns.flags.writeable
    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    assert np.allclose(turns, Rotation.from_rotvec(axes * 0.1).as_matrix(), atol=1e-15)


def test_the_surface_points_are_half_a_cell_apart():
    assert heightmap.SURFACE_SPACING_M == CELL_M / 2


def _forget_surface_points(object_set: ObjectSet) -> ObjectSet:
    """The set as an older stackplan wrote it: no surface points listed nor stored."""
    for obj in object_set:
        path = obj.folder / "object.json"
        data = json.loads(path.read_text())
        (obj.folder / data["files"].pop("surface_points")["file"]).unlink()
        path.write_text(json.dumps(data))
    return load_object_set(object_set.root)


def test_the_planner_reads_the_stored_points_and_computes_them_when_none_are(
    make_set, quick_contact
):
    meshes = {
        "low": trimesh.creation.box([0.12, 0.1, 0.05]),
        "up": trimesh.creation.box([0.08, 0.06, 0.04]),
    }
    stored = make_set(meshes)
    for obj in stored:
        assert np.array_equal(
            _surface_points(str(obj.folder), obj.sha256),
            heightmap.union_surface_points(
                collision_parts(obj), spacing_m=heightmap.SURFACE_SPACING_M
            ),
        )
    first = run_planner(stored, planner="contact", parameters=quick_contact, seed=1)
    older = _forget_surface_points(make_set(meshes))
    second = run_planner(older, planner="contact", parameters=quick_contact, seed=1)
    assert first.count == second.count == 2
    for a, b in zip(first.placements, second.placements, strict=True):
        assert a.object_id == b.object_id
        assert np.array_equal(a.pose.position, b.pose.position)
        assert np.array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)


def test_a_listed_surface_points_file_that_is_missing_stops_the_plan(make_set, quick_contact):
    objects = make_set({"box": trimesh.creation.box([0.1, 0.1, 0.05])})
    path = objects.get("box").folder / "surface.npy"
    path.unlink()
    with pytest.raises(InputFileError, match=rf"^{path}: surface points file not found"):
        shape_of(objects.get("box"), resting=1, yaws=1, rng=np.random.default_rng(0))
