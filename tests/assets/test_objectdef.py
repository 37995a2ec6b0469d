import json

import numpy as np
import pytest
import trimesh

from stackplan.assets import load_object, load_object_set
from stackplan.errors import InputFileError


def test_box_definition_has_analytic_mass_and_inertia(make_set):
    objects = make_set({"b": trimesh.creation.box([0.2, 0.1, 0.05])})
    box = objects.get("b")
    mass = 0.2 * 0.1 * 0.05 * 2650.0
    assert box.mass_kg == pytest.approx(mass, rel=1e-9)
    expected = sorted(mass / 12.0 * np.array([0.1**2 + 0.05**2, 0.2**2 + 0.05**2, 0.2**2 + 0.1**2]))
    assert np.allclose(box.inertia_diagonal_kg_m2, expected, rtol=1e-9)
    assert np.allclose(sorted(box.extents_m), [0.05, 0.1, 0.2])
    assert np.allclose(box.bounds_m.sum(axis=0), 0.0, atol=1e-12)  # centred on the COM


def test_missing_manifest_names_the_file(tmp_path):
    with pytest.raises(InputFileError, match=r"objects.json: objects manifest not found"):
        load_object_set(tmp_path)


def test_malformed_object_json_names_the_key(make_set):
    objects = make_set({"b": trimesh.creation.box([0.1, 0.1, 0.1])})
    path = objects.get("b").folder / "object.json"
    data = json.loads(path.read_text())
    data["mass_kg"] = -1
    path.write_text(json.dumps(data))
    with pytest.raises(InputFileError, match=r"object.json: mass_kg must be positive"):
        load_object(path.parent)


def two_box_object(folder):
    """An object of two overlapping, turned boxes as its fine parts (vertices that the OBJ
    files round)."""
    from scipy.spatial.transform import Rotation

    from stackplan.assets import write_object_folder
    from stackplan.geometry.massprops import principal_frame

    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_euler("xyz", [0.3, 0.2, 0.7]).as_matrix()
    parts = [trimesh.creation.box([0.08, 0.05, 0.04]), trimesh.creation.box([0.05, 0.07, 0.03])]
    parts[1].apply_translation([0.03, 0.01, 0.02])
    for part in parts:
        part.apply_transform(turn)
    mesh, props = principal_frame(trimesh.creation.box([0.08, 0.05, 0.04]), 2650.0, name="two")
    return write_object_folder(
        folder, object_id="two", mesh=mesh, convex_parts=parts, fine_parts=parts, props=props
    )


def test_the_stored_surface_points_are_those_of_the_parts_read_back(tmp_path):
    from stackplan.geometry.heightmap import SURFACE_SPACING_M, union_surface_points

    files = two_box_object(tmp_path / "two")
    data = json.loads(files.object_json.read_text())
    entry = data["files"]["surface_points"]
    assert entry == {"file": "surface.npy", "spacing_m": SURFACE_SPACING_M}
    assert files.surface_points == files.folder / "surface.npy"
    reloaded = [
        trimesh.load(files.folder / name, force="mesh", process=False)
        for name in data["files"]["fine_parts"]
    ]
    expected = union_surface_points(reloaded, spacing_m=SURFACE_SPACING_M)
    stored = np.load(files.surface_points)
    assert stored.dtype == np.float64 and stored.shape == expected.shape
    assert np.array_equal(stored, expected)  # bit for bit
    assert not [p.name for p in files.folder.iterdir() if p.name.startswith(".")]


def test_stored_surface_points_at_another_spacing_or_unlisted_are_not_read(tmp_path):
    from stackplan.assets.objectdef import stored_surface_points
    from stackplan.geometry.heightmap import SURFACE_SPACING_M

    files = two_box_object(tmp_path / "two")
    obj = load_object(files.folder)
    assert np.array_equal(
        stored_surface_points(obj, SURFACE_SPACING_M), np.load(files.surface_points)
    )
    assert stored_surface_points(obj, 0.002) is None
    data = json.loads(files.object_json.read_text())
    del data["files"]["surface_points"]
    files.object_json.write_text(json.dumps(data))
    assert stored_surface_points(load_object(files.folder), SURFACE_SPACING_M) is None


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "surface points file not found"),
        (b"not an array", r"not a .npy array of surface points \(no .npy header\)$"),
        (b"", r"not a .npy array of surface points \(no .npy header\)$"),
        (
            np.zeros((4, 2)),
            r"surface points must be float64 of shape \(n, 3\), got float64 of shape \(4, 2\)",
        ),
        (
            np.zeros((4, 3), dtype=np.float32),
            r"surface points must be float64 of shape \(n, 3\), got float32",
        ),
        (
            np.zeros((0, 3)),
            r"surface points must be float64 of shape \(n, 3\), got float64 of shape \(0, 3\)",
        ),
        (np.array([[0.0, np.nan, 0.0]]), "surface points must be finite"),
        (np.array([{"a": 1}], dtype=object), "not a .npy array of surface points"),
    ],
)
def test_a_bad_surface_points_file_names_the_file(tmp_path, content, message):
    from stackplan.assets.objectdef import stored_surface_points
    from stackplan.geometry.heightmap import SURFACE_SPACING_M

    files = two_box_object(tmp_path / "two")
    path = files.surface_points
    path.unlink()
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        np.save(path, content, allow_pickle=True)
    obj = load_object(files.folder)
    with pytest.raises(InputFileError, match=rf"^{tmp_path}/two/surface.npy: {message}") as info:
        stored_surface_points(obj, SURFACE_SPACING_M)
    assert "\n" not in str(info.value)


def test_a_malformed_surface_points_entry_names_object_json(tmp_path):
    from stackplan.assets.objectdef import stored_surface_points

    files = two_box_object(tmp_path / "two")
    data = json.loads(files.object_json.read_text())
    data["files"]["surface_points"] = "surface.npy"
    files.object_json.write_text(json.dumps(data))
    with pytest.raises(InputFileError, match=r"object.json: files.surface_points must be"):
        stored_surface_points(load_object(files.folder), 0.0015)
