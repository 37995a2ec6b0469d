"""The scan reader: OBJ parsing, other formats through trimesh, units, and its errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from stackplan.errors import GeometryError, InputFileError, ParameterError, StackplanError
from stackplan.geometry.scanio import obj_text, parse_obj_text, ply_bytes, read_scan

CUBE_OBJ = """# a unit cube as quads, with texture and normal indices
o cube
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vn 0 0 1
f 1/1/1 4/1/1 3/1/1 2/1/1
f 5//1 6//1 7//1 8//1
f 1 2 6 5
f 2 3 7 6
f -5 -1 -2 -6
f 4 1 5 8
"""


def test_quads_are_triangulated_and_indices_resolved():
    vertices, faces = parse_obj_text(CUBE_OBJ)
    assert vertices.shape == (8, 3)
    assert faces.shape == (12, 3)
    mesh = trimesh.Trimesh(vertices, faces)
    assert mesh.is_watertight
    assert abs(abs(mesh.volume) - 1.0) < 1e-12


def test_negative_indices_count_from_the_end():
    _, faces = parse_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n")
    assert faces.tolist() == [[0, 1, 2]]


def test_vertices_only_obj_is_a_point_cloud(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text(obj_text(np.random.default_rng(0).random((50, 3))))
    scan = read_scan(path)
    assert scan.is_point_cloud and scan.vertices.shape == (50, 3)


@pytest.mark.parametrize(("units", "scale"), [("m", 1.0), ("cm", 0.01), ("mm", 0.001)])
def test_units_scale_to_metres(tmp_path, units, scale):
    path = tmp_path / "cube.obj"
    path.write_text(CUBE_OBJ)
    scan = read_scan(path, units=units)
    assert np.allclose(scan.vertices.max(axis=0), scale)


def test_ply_mesh_and_points_and_stl_round_trip(tmp_path):
    box = trimesh.creation.box([0.1, 0.2, 0.3])
    (tmp_path / "box.ply").write_bytes(ply_bytes(box.vertices, box.faces))
    (tmp_path / "pts.ply").write_bytes(ply_bytes(box.vertices))
    box.export(tmp_path / "box.stl")
    scan = read_scan(tmp_path / "box.ply")
    assert abs(scan.mesh().volume - box.volume) < 1e-12
    assert read_scan(tmp_path / "pts.ply").is_point_cloud
    stl = read_scan(tmp_path / "box.stl")
    assert abs(abs(stl.mesh().volume) - box.volume) < 1e-9


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("v 0 0\n", "line 1: a vertex needs three numbers"),
        ("v 0 0 zero\n", "line 1: a vertex needs three numbers"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "line 4: face index 4 out of range"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "face index 0"),
        ("v 0 0 0\nv 1 0 0\nf 1 2\n", "a face needs at least three vertices"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 a 2\n", "bad face vertex"),
    ],
)
def test_malformed_obj_names_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(InputFileError, match=message) as info:
        read_scan(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_reader_errors(tmp_path):
    with pytest.raises(InputFileError, match="scan file not found"):
        read_scan(tmp_path / "missing.obj")
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(InputFileError, match="empty"):
        read_scan(tmp_path / "empty.obj")
    (tmp_path / "comments.obj").write_text("# nothing here\n")
    with pytest.raises(InputFileError, match="holds no vertices"):
        read_scan(tmp_path / "comments.obj")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 inf 0\n")
    with pytest.raises(GeometryError, match="2 vertices with NaN or infinite"):
        read_scan(tmp_path / "nan.obj")
    (tmp_path / "scan.xyz").write_text("0 0 0\n")
    with pytest.raises(InputFileError, match="unsupported scan format"):
        read_scan(tmp_path / "scan.xyz")
    (tmp_path / "junk.stl").write_bytes(b"hello, not a mesh at all")
    with pytest.raises(InputFileError, match=r"junk\.stl"):
        read_scan(tmp_path / "junk.stl")
    (tmp_path / "binary.obj").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputFileError, match="not a text OBJ"):
        read_scan(tmp_path / "binary.obj")
    with pytest.raises(ParameterError, match="units"):
        read_scan(tmp_path / "nan.obj", units="km")


_RECORD = st.one_of(
    st.builds(
        "v {} {} {}".format,
        *[st.one_of(st.floats(allow_nan=True), st.text(max_size=4))] * 3,
    ),
    st.builds(
        lambda idx: "f " + " ".join(idx),
        st.lists(
            st.one_of(
                st.integers(-12, 12).map(str),
                st.builds(
                    "{}/{}/{}".format, st.integers(-5, 9), st.integers(0, 3), st.text(max_size=2)
                ),
                st.text(max_size=3),
            ),
            max_size=6,
        ),
    ),
    st.sampled_from(["vt 0 0", "vn 0 0 1", "o x", "g", "s off", "#", "", "usemtl m", "l 1 2"]),
    st.text(max_size=20),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(_RECORD, max_size=30), st.integers(min_value=0, max_value=400))
def test_fuzzed_and_truncated_obj_loads_or_raises_our_error(tmp_path_factory, records, cut):
    text = "\n".join(records)
    text = text[: max(0, len(text) - cut)] if cut % 3 == 0 else text
    path = tmp_path_factory.mktemp("fuzz") / "scene.obj"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        scan = read_scan(path)
    except StackplanError as exc:
        assert "\n" not in str(exc)
        return
    assert np.all(np.isfinite(scan.vertices))
    if scan.faces is not None:
        assert scan.faces.min() >= 0 and scan.faces.max() < len(scan.vertices)


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=10_000))
def test_truncated_real_scene_loads_or_raises_our_error(tmp_path_factory, cut):
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    text = obj_text(box.vertices, box.faces)
    path = tmp_path_factory.mktemp("cut") / "scene.obj"
    path.write_text(text[: len(text) * cut // 10_000])
    try:
        read_scan(path)
    except StackplanError:
        pass
