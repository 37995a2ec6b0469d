"""``stackplan rocks`` and ``stackplan preprocess``: outputs, and one-line errors for bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh

from stackplan.assets import load_object_set
from stackplan.cli.main import main
from stackplan.geometry.scanio import obj_text

FAST = [
    *("--param", "coacd_fine_threshold=0.3"),
    *("--param", "coacd_mcts_iterations=10"),
    *("--param", "coacd_resolution=500"),
    *("--workers", "1"),
]


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _obj(path, *meshes):
    scene = trimesh.util.concatenate(list(meshes))
    path.write_text(obj_text(scene.vertices, scene.faces))
    return path


def _box(size, at=(0, 0, 0)):
    box = trimesh.creation.box([size] * 3)
    box.apply_translation(at)
    return box


def test_rocks_then_preprocess(tmp_path, capsys):
    scene = tmp_path / "scene.obj"
    code, out, _ = _run(
        capsys, "rocks", scene, "--count", 3, "--seed", 2, "--ground", "--max-size-m", 0.1
    )
    assert code == 0 and "3 rocks on a ground plane" in out
    assert "seed=2" in scene.read_text().splitlines()[0]
    code, out, err = _run(
        capsys, "preprocess", scene, "--out", tmp_path / "objs", "--cache", tmp_path / "c", *FAST
    )
    assert code == 0, err
    assert "3 objects" in out and "dropped: ground" in out
    objects = load_object_set(tmp_path / "objs")
    assert len(objects) == 3
    manifest = objects.manifest
    assert manifest["parameters"]["decomposition"]["coacd_fine_threshold"] == 0.3
    # an existing output is kept unless --overwrite
    code, _, err = _run(capsys, "preprocess", scene, "--out", tmp_path / "objs", *FAST)
    assert code == 2 and "--overwrite" in err
    code, out, _ = _run(
        capsys,
        "preprocess",
        scene,
        "--out",
        tmp_path / "objs",
        "--overwrite",
        "--cache",
        tmp_path / "c",
        *FAST,
    )
    assert code == 0 and "3 objects reused from the cache" in out


def test_points_scene_is_written(tmp_path, capsys):
    code, _, _ = _run(capsys, "rocks", tmp_path / "p.ply", "--count", 2, "--points", 5000)
    assert code == 0
    code, _, err = _run(capsys, "rocks", tmp_path / "p.ply", "--count", 2)
    assert code == 2 and "exists" in err
    code, _, err = _run(capsys, "rocks", tmp_path / "p.xyz", "--count", 2)
    assert code == 2 and ".obj or .ply" in err
    code, _, err = _run(capsys, "rocks", tmp_path / "k.obj", "--kinds", "slab,pebble")
    assert code == 2 and "kinds must be" in err and "'slab,pebble'" in err
    assert not (tmp_path / "k.obj").exists()


def _bad_inputs(tmp_path):
    cases = {}
    cases["missing"] = (tmp_path / "nope.obj", [], "nope.obj: scan file not found")
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 this is not a mesh")
    cases["not a mesh"] = (junk, [], "junk.stl: not a readable mesh")
    text = tmp_path / "text.obj"
    text.write_text("hello world\nv 1 2\n")
    cases["not a mesh (obj)"] = (text, [], "text.obj: line 2: a vertex needs three numbers")
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    cases["empty file"] = (empty, [], "empty.obj: the scan file is empty")
    nothing = tmp_path / "nothing.obj"
    nothing.write_text("# exported by a scanner\no scene\n")
    cases["empty scene"] = (nothing, [], "nothing.obj: the scan holds no vertices")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")
    cases["nan"] = (nan, [], "nan.obj: 1 vertex with NaN or infinite coordinates")
    inf = tmp_path / "inf.obj"
    inf.write_text("v 0 0 0\nv 1 0 0\nv 0 1 -inf\nf 1 2 3\n")
    cases["inf"] = (inf, [], "inf.obj: 1 vertex with NaN or infinite coordinates")
    crumbs = _obj(tmp_path / "crumbs.obj", _box(0.01), _box(0.005, (0.1, 0, 0)))
    cases["nothing above threshold"] = (
        crumbs,
        [],
        "crumbs.obj: no object above the size threshold",
    )
    quad = trimesh.Trimesh(
        [[1, 0, 0], [1.1, 0, 0], [1.1, 0.1, 0], [1, 0.1, 0]], [[0, 1, 2], [0, 2, 3]]
    )
    flat = _obj(tmp_path / "flat.obj", _box(0.05), quad)
    cases["zero volume"] = (flat, [], f"{flat}: obj_001: zero volume")
    triangle = tmp_path / "triangle.obj"
    triangle.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    cases["one triangle"] = (
        triangle,
        [],
        f"{triangle}: obj_000: zero volume (only 1 usable face)",
    )
    huge = _obj(tmp_path / "huge.obj", _box(2000.0))
    cases["2 km rock"] = (huge, [], "huge.obj: object 0 is 2000 m across")
    in_mm = _obj(tmp_path / "in_mm.obj", _box(200.0))
    cases["absurd units"] = (in_mm, ["--units", "m"], "are --units right")
    points = np.random.default_rng(0).normal(size=(3000, 3))
    points = 50.0 * points / np.linalg.norm(points, axis=1, keepdims=True)  # a 10 cm ball in mm
    cloud_mm = tmp_path / "cloud_mm.obj"
    cloud_mm.write_text(obj_text(points))
    cases["points in mm read as m"] = (cloud_mm, [], "cloud_mm.obj: neighbouring points are")
    return cases


CASES = [
    "missing",
    "not a mesh",
    "not a mesh (obj)",
    "empty file",
    "empty scene",
    "nan",
    "inf",
    "nothing above threshold",
    "zero volume",
    "one triangle",
    "2 km rock",
    "absurd units",
    "points in mm read as m",
]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_gives_one_line_error(tmp_path, capsys, case):
    path, extra, message = _bad_inputs(tmp_path)[case]
    code, _, err = _run(
        capsys,
        "preprocess",
        path,
        "--out",
        tmp_path / "out",
        "--cache",
        tmp_path / "c",
        *extra,
        *FAST,
    )
    assert code == 2
    lines = err.splitlines()  # the error alone: no progress bar before it
    assert len(lines) == 1 and lines[0].startswith("stackplan: error: "), err
    assert message in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists(), "a failed run leaves no output"


def test_same_box_in_mm_is_fine(tmp_path, capsys):
    in_mm = _obj(tmp_path / "in_mm.obj", _box(200.0))
    code, _, err = _run(
        capsys,
        "preprocess",
        in_mm,
        "--units",
        "mm",
        "--out",
        tmp_path / "o",
        "--cache",
        tmp_path / "c",
        *FAST,
    )
    assert code == 0, err
    obj = load_object_set(tmp_path / "o").objects[0]
    assert obj.mass_kg == pytest.approx(0.2**3 * 2650.0)
    assert np.allclose(sorted(obj.extents_m), [0.2] * 3)


def test_rocks_checks_its_parameters_before_its_output(tmp_path, capsys):
    existing = tmp_path / "scene.obj"
    existing.write_text("keep me")
    code, _, err = _run(capsys, "rocks", existing, "--count", 0)
    assert code == 2 and "count" in err and "exists" not in err
    code, out, _ = _run(capsys, "rocks", tmp_path / "one.obj", "--count", 1)
    assert code == 0 and out.startswith(f"wrote {tmp_path / 'one.obj'}: 1 rock as a mesh")
    assert existing.read_text() == "keep me"


def test_the_scan_and_parameters_are_checked_before_the_output(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("keep me")
    box = _obj(tmp_path / "box.obj", _box(0.1))
    for scan, extra, message in [
        (tmp_path / "nope.obj", [], "nope.obj: scan file not found"),
        (box, ["--param", "colour=red"], "--param colour: no such parameter (known: "),
        (box, ["--param", "coacd_mcts_iterations=0"], "coacd_mcts_iterations must be"),
        (box, ["--units", "km"], "invalid choice: 'km'"),
    ]:
        try:
            code, _, err = _run(capsys, "preprocess", scan, "--out", out, *extra)
        except SystemExit as exc:  # argparse's own errors exit
            code, err = exc.code, capsys.readouterr().err
        assert code == 2 and message in err and "exists" not in err, err
    code, _, err = _run(capsys, "preprocess", box, "--out", out, *FAST)
    assert code == 2 and f"{out}: exists and is not empty; pass --overwrite" in err
    assert (out / "keep.txt").read_text() == "keep me"


def test_decomposition_parameters_go_through_param(tmp_path, capsys):
    box = _obj(tmp_path / "box.obj", _box(0.1))
    argv = ["preprocess", box, "--out", tmp_path / "o", "--cache", tmp_path / "c", *FAST]
    code, out, err = _run(capsys, *argv, "--param", "max_parts=3", "--param", "voxel_m=0.004")
    assert code == 0, err
    assert out.startswith(f"wrote {tmp_path / 'o'}: 1 object from {box}")
    parameters = load_object_set(tmp_path / "o").manifest["parameters"]
    assert parameters["decomposition"]["max_parts"] == 3
    assert parameters["decomposition"]["coacd_mcts_iterations"] == 10  # FAST's
    assert parameters["reconstruction"]["voxel_m"] == 0.004


def test_the_decomposer_is_a_flag_and_its_settings_params():
    from stackplan.cli.main import build_parser
    from stackplan.cli.preprocess import params_from_args

    argv = ["preprocess", "s.obj", "--out", "o", "--decomposer", "vhacd"]
    args = build_parser().parse_args([*argv, "--param", "vhacd_fine_hulls=4"])
    params = params_from_args(args)
    assert params.decomposition.decomposer == "vhacd"
    assert params.decomposition.vhacd_fine_hulls == 4
    assert params.decomposition.max_parts == 32  # untouched: the default


def test_bad_parameter_is_one_line(tmp_path, capsys):
    box = _obj(tmp_path / "box.obj", _box(0.1))
    code, _, err = _run(capsys, "preprocess", box, "--out", tmp_path / "o", "--density-kg-m3", -1)
    assert code == 2 and "density must be positive" in err


def test_installed_command_runs(tmp_path):
    """The console entry point, in a fresh interpreter."""
    scene = tmp_path / "s.obj"
    run = subprocess.run(
        [sys.executable, "-m", "stackplan.cli.main", "rocks", str(scene), "--count", "2"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "stackplan.cli.main",
            "preprocess",
            str(tmp_path / "missing.obj"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert run.stderr.strip().splitlines()[-1].startswith("stackplan: error:")
    assert "Traceback" not in run.stderr


# ----------------------------------------------------------------------------- folders


def _folder(path, files):
    """A folder of files: name -> text, or a mesh (written as OBJ)."""
    path.mkdir()
    for name, content in files.items():
        if isinstance(content, trimesh.Trimesh):
            content = obj_text(content.vertices, content.faces)
        (path / name).write_text(content)
    return path


def test_a_folder_of_stones_in_cm(tmp_path, capsys):
    chipped = trimesh.util.concatenate([_box(8.0), _box(1.5, (20, 0, 0))])
    folder = _folder(
        tmp_path / "stones", {"s2.obj": _box(6.0), "s1.obj": chipped, "LICENSE": "MIT\n"}
    )
    code, out, err = _run(
        capsys,
        "preprocess",
        folder,
        "--units",
        "cm",
        "--out",
        tmp_path / "o",
        "--cache",
        tmp_path / "c",
        *FAST,
    )
    assert code == 0, err
    assert f"2 objects from {folder}" in out
    assert "  s1: 1.357 kg, 8.0 x 8.0 x 8.0 cm" in out and "  s2: 0.572 kg" in out
    assert "dropped: 1 piece besides the largest component of their file (largest 1.5 cm" in out
    objects = load_object_set(tmp_path / "o")
    assert objects.ids == ("s1", "s2")
    assert objects.manifest["source"]["folder"] == str(folder)


def _bad_folders():
    """case -> (files, the file named or "" for the folder, the problem)."""
    good = _box(10.0)
    flat = trimesh.Trimesh([[0, 0, 0], [9, 0, 0], [9, 9, 0], [0, 9, 0]], [[0, 1, 2], [0, 2, 3]])
    return {
        "empty folder": ({}, "", "the folder is empty"),
        "no mesh file": (
            {"README.md": "stones\n", "x.txt": "1"},
            "",
            "no .obj, .ply or .stl files in the folder (2 other entries)",
        ),
        "malformed file": (
            {"a.obj": good, "b.obj": "v 1 2\n"},
            "b.obj",
            "line 1: a vertex needs three numbers",
        ),
        "empty file": ({"a.obj": good, "b.obj": ""}, "b.obj", "the scan file is empty"),
        "points only": ({"a.obj": obj_text(good.vertices)}, "a.obj", "holds points but no faces"),
        "zero volume": ({"a.obj": good, "flat.obj": flat}, "flat.obj", "zero volume"),
        "two files one id": (
            {"a.obj": good, "a.ply": good},
            "",
            "a.obj and a.ply would both be object 'a'",
        ),
        "bad id": ({"my stone.obj": good}, "my stone.obj", "'my stone' cannot name an object"),
        "below min size": (
            {"a.obj": good, "pebble.obj": _box(1.0)},
            "pebble.obj",
            "the object is 0.01 m across, smaller than min_size_m 0.02 m",
        ),
        "cm read as m": (
            {"a.obj": _box(2000.0)},
            "a.obj",
            "the object is 20 m across, larger than max_size_m 5.0 m",
        ),
    }


@pytest.mark.parametrize("case", list(_bad_folders()))
def test_a_bad_folder_gives_one_line_error_naming_the_file(tmp_path, capsys, case):
    files, where, problem = _bad_folders()[case]
    folder = _folder(tmp_path / case.replace(" ", "_"), files)
    code, _, err = _run(
        capsys,
        "preprocess",
        folder,
        "--units",
        "cm",
        "--out",
        tmp_path / "out",
        "--cache",
        tmp_path / "c",
        *FAST,
    )
    assert code == 2
    lines = [line for line in err.splitlines() if line.startswith("stackplan: error:")]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"stackplan: error: {folder / where if where else folder}: ")
    assert problem in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists(), "a failed run leaves no output"
