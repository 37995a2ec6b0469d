"""The verify, render and export commands through ``stackplan.cli.main.main``."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh
from PIL import Image

from stackplan.cli.main import main


def run_json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_verify_json_says_a_plain_stack_stands(capsys, plan_file):
    code, data = run_json(capsys, ["verify", str(plan_file([0.0, 0.0, 0.0])), "--json"])
    assert code == 0
    assert data["stands"] is True
    assert data["standing_rate"] is None
    assert len(data["objects"]) == 3


def test_verify_of_a_falling_tower_exits_0_and_says_so_or_1_with_check(capsys, plan_file):
    path = plan_file([0.0, 0.07])
    code, data = run_json(capsys, ["verify", str(path), "--json"])
    assert code == 0 and data["stands"] is False
    assert data["objects"][1]["failure"] == "fell"
    assert main(["verify", str(path), "--check"]) == 1
    text = capsys.readouterr().out
    assert "does NOT stand" in text and "fell" in text


def test_verify_with_noise_reports_the_standing_rate_and_seed(capsys, tmp_path, plan_file):
    path = plan_file([0.0, 0.0])
    out = tmp_path / "report.json"
    argv = ["verify", str(path), "--noise-mm", "1.5", "--noise-deg", "1", "--trials", "3"]
    code, data = run_json(capsys, [*argv, "--seed", "7", "--json", "--out", str(out)])
    assert code == 0
    assert data["standing_rate"] == 1.0
    assert data["seed"] == 7 and len(data["trials"]) == 3
    assert data["parameters"]["noise_mm"] == 1.5
    assert json.loads(out.read_text()) == data
    assert main([*argv, "--seed", "7"]) == 0
    assert "standing rate 1.00 (3 of 3 trials, seed 7)" in capsys.readouterr().out


def test_verify_thresholds_are_options(capsys, plan_file):
    path = plan_file([0.0, 0.0])
    code, data = run_json(capsys, ["verify", str(path), "--json", "--rotation-deg", "1e-6"])
    assert code == 0 and data["stands"] is False  # even settling turns more than that
    assert data["parameters"]["rotation_deg"] == 1e-6


def test_render_writes_png_and_gif_and_export_writes_glb(capsys, tmp_path, plan_file):
    path = plan_file([0.0, 0.0, 0.01])
    png, gif, glb = tmp_path / "tower.png", tmp_path / "build.gif", tmp_path / "tower.glb"
    small = ["--width", "64", "--height", "80"]
    assert main(["render", str(path), "--out", str(png), "--gif", str(gif), *small]) == 0
    with Image.open(png) as image:
        assert image.size[1] > 80
        assert json.loads(image.text["stackplan"])["plan"] == str(path)
    with Image.open(gif) as image:
        assert image.n_frames == 3
    assert main(["export", str(path), "--out", str(glb)]) == 0
    assert len(trimesh.load(glb).geometry) == 3
    out = capsys.readouterr().out
    assert f"wrote {png}" in out and f"wrote {gif} (3 frames)" in out and f"wrote {glb}" in out


def _break(kind: str, tmp_path: Path, plan_path: Path, box_set) -> tuple[list[str], str]:
    """Damage the input one way; return extra argv and the message to expect."""
    if kind == "missing plan":
        plan_path.unlink()
        return [], "plan file not found"
    if kind == "malformed plan":
        plan_path.write_text('{"format": "stackplan.plan", "steps": [')
        return [], "malformed plan file (line 1"
    if kind == "not a plan":
        plan_path.write_text(json.dumps({"format": "something else"}))
        return [], "not a stackplan plan"
    if kind == "bad step":
        data = json.loads(plan_path.read_text())
        data["steps"][0]["quaternion_xyzw"] = [0, 0, 0]
        plan_path.write_text(json.dumps(data))
        return [], "steps[0]: bad pose"
    if kind == "missing objects folder":
        return ["--objects", str(tmp_path / "nowhere")], "objects folder not found"
    if kind == "changed object":
        object_json = box_set.get(json.loads(plan_path.read_text())["steps"][1]["object"])
        path = object_json.folder / "object.json"
        data = json.loads(path.read_text())
        data["mass_kg"] *= 2
        path.write_text(json.dumps(data))
        return [], "changed since the plan was made"
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind",
    [
        "missing plan",
        "malformed plan",
        "not a plan",
        "bad step",
        "missing objects folder",
        "changed object",
    ],
)
@pytest.mark.parametrize("command", ["verify", "render", "export"])
def test_bad_inputs_give_one_line_and_exit_2(capsys, tmp_path, plan_file, box_set, kind, command):
    path = plan_file([0.0, 0.0])
    extra, message = _break(kind, tmp_path, path, box_set)
    outputs = {
        "verify": [],
        "render": ["--out", str(tmp_path / "t.png")],
        "export": ["--out", str(tmp_path / "t.glb")],
    }
    code = main([command, str(path), *outputs[command], *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("stackplan: error: ")
    assert message in err[0]
    assert not (tmp_path / "t.png").exists() and not (tmp_path / "t.glb").exists()


def test_verify_names_the_plan_file_of_bad_simulation_parameters(capsys, tmp_path, plan_file):
    path = plan_file([0.0, 0.0])
    data = json.loads(path.read_text())
    data["simulation"]["solver_iterations"] = "many"
    path.write_text(json.dumps(data))
    out = tmp_path / "report.json"
    assert main(["verify", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"stackplan: error: {path}: bad simulation parameters "
        "(solver_iterations must be an integer >= 1, got 'many')"
    ]
    assert not out.exists()


def test_bad_options_of_render_and_export(capsys, tmp_path, plan_file):
    path = plan_file([0.0])
    assert main(["render", str(path)]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert main(["export", str(path), "--out", str(tmp_path / "tower.png")]) == 2
    assert "the suffix must be .glb, .xml, .sdf or .json" in capsys.readouterr().err
    assert main(["export", str(path), "--out", str(tmp_path / "t.json"), "--base-frame", "1"]) == 2
    assert "--base-frame '1': expected 3 or 7 finite numbers" in capsys.readouterr().err
    assert main(["verify", str(path), "--noise-mm", "-1"]) == 2
    assert "noise_mm must be a number >= 0" in capsys.readouterr().err


def test_export_reads_the_plan_before_it_judges_the_output_name(capsys, tmp_path):
    assert main(["export", str(tmp_path / "none.json"), "--out", str(tmp_path / "t.png")]) == 2
    err = capsys.readouterr().err
    assert "none.json: plan file not found" in err and ".glb" not in err


def test_one_object_one_view_one_frame(capsys, tmp_path, plan_file):
    path = plan_file([0.0])
    png, gif, glb = tmp_path / "t.png", tmp_path / "b.gif", tmp_path / "t.glb"
    small = ["--width", "48", "--height", "48", "--views", "1"]
    assert main(["render", str(path), "--out", str(png), "--gif", str(gif), *small]) == 0
    assert main(["export", str(path), "--out", str(glb)]) == 0
    assert main(["verify", str(path), "--noise-mm", "1", "--trials", "1"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {png} (1 view of 1 object)" in out and f"wrote {gif} (1 frame)" in out
    assert f"wrote {glb} (1 object, glb)" in out
    assert f"verify {path} in pybullet: 1 object, " in out and "(1 of 1 trial, seed 0)" in out


def test_export_to_a_folder_writes_every_format_and_verify_runs_in_mujoco(
    capsys, tmp_path, plan_file
):
    pytest.importorskip("mujoco")
    path = plan_file([0.0, 0.0])
    out = tmp_path / "tower"
    assert main(["export", str(path), "--out", str(out), "--base-frame", "1,0,0"]) == 0
    names = {"tower.glb", "scene.xml", "world.sdf", "pickplace.json", "urdf", "meshes"}
    assert {p.name for p in out.iterdir()} == names
    assert main(["export", str(path), "--out", str(out)]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    steps = json.loads((out / "pickplace.json").read_text())["steps"]
    assert steps[0]["actions"][1]["position"][0] == pytest.approx(-1.0)
    capsys.readouterr()
    assert main(["verify", str(path), "--engine", "mujoco", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["engine"] == "mujoco"
    assert report["stands"]


def _installed_command() -> str:
    beside = Path(sys.executable).with_name("stackplan")
    found = str(beside) if beside.exists() else shutil.which("stackplan")
    if found is None:
        pytest.skip("the stackplan command is not installed")
    return found


def test_the_installed_command_verifies_and_rejects_a_missing_plan(tmp_path, plan_file):
    command = _installed_command()
    path = plan_file([0.0, 0.0])
    done = subprocess.run(
        [command, "verify", str(path), "--json"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["stands"] is True
    done = subprocess.run(
        [command, "verify", str(tmp_path / "none.json")], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert f"stackplan: error: {tmp_path / 'none.json'}: plan file not found" in done.stderr
