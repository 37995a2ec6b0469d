"""``stackplan demo`` on a tiny stand-in for the demo stones (the real run takes minutes)."""

import json

import pytest
from PIL import Image

import stackplan.cli.demo as demo
from stackplan.cli.main import main
from stackplan.planfile import load_plan
from stackplan.planning.api import run_planner


@pytest.fixture
def quick_demo(monkeypatch, make_set, quick_contact):
    """Two boxes instead of the demo stones, and the default planner with a small search."""
    import trimesh

    objects = make_set({f"box{i}": trimesh.creation.box([0.1, 0.08, 0.05]) for i in range(2)})
    calls = {}

    def fake_demo_objects(cache_dir=None, *, progress=None):
        calls["cache_dir"] = cache_dir
        return objects.root

    def quick_planner(object_set, **kwargs):
        calls["planner"] = kwargs["planner"]
        return run_planner(object_set, parameters=quick_contact, **kwargs)

    monkeypatch.setattr(demo, "demo_objects", fake_demo_objects)
    monkeypatch.setattr(demo, "run_planner", quick_planner)
    return calls


def test_demo_writes_every_output_and_prints_the_summary(capsys, tmp_path, quick_demo):
    out = tmp_path / "demo-out"
    assert main(["demo", "--out", str(out), "--seed", "3", "--cache", str(tmp_path / "c")]) == 0
    assert quick_demo == {"cache_dir": tmp_path / "c", "planner": demo.DEFAULT_PLANNER}
    names = sorted(p.name for p in out.iterdir())
    expected = ["build.gif", "demo.json", "plan.json", "summary.txt", "tower.glb", "tower.png"]
    assert names == sorted([*expected, "verify.json"])
    plan = load_plan(out / "plan.json")
    assert plan.seed == 3 and plan.count == 2
    report = json.loads((out / "verify.json").read_text())
    assert report["stands"] is True
    with Image.open(out / "build.gif") as gif:
        assert gif.n_frames == plan.count
    data = json.loads((out / "demo.json").read_text())
    assert data["tower"]["count"] == 2 and data["verify"]["stands"] is True
    assert [s["stage"] for s in data["stages"]] == [
        "preprocess",
        "plan",
        "verify",
        "render",
        "export",
    ]
    printed = capsys.readouterr().out
    assert "objects in the tower : 2" in printed
    assert "search               : stopped: every object was placed" in printed
    assert data["tower"]["search"] == [
        "stopped: every object was placed",
        "searched 2 towers, up to 2 objects high; the tallest that held in its confirmations "
        "(a nominal build) has 2",
    ]
    assert "stackplan demo: 2 demo stones, planner contact" in printed
    assert "stands               : yes" in printed
    # verified as the benchmark verifies: nominally and under a robot's placement errors
    rate = report["standing_rate"]
    assert len(report["trials"]) == 10 and report["parameters"]["noise_deg"] == 2.0
    assert f"standing rate        : {rate:.2f} with placement noise 2 mm, 2 deg (10 trials)" in (
        printed
    )
    assert str(out / "tower.png") in printed and "total" in printed
    assert (out / "summary.txt").read_text().strip() == printed.strip()


def test_demo_replaces_its_own_output_but_never_another_folder(capsys, tmp_path, quick_demo):
    out = tmp_path / "demo-out"
    assert main(["demo", "--out", str(out), "--no-gif"]) == 0
    (out / "stale.txt").write_text("from an older run")
    assert main(["demo", "--out", str(out), "--no-gif"]) == 0
    assert not (out / "stale.txt").exists() and not (out / "build.gif").exists()
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    capsys.readouterr()
    assert main(["demo", "--out", str(precious)]) == 2
    assert "is not a stackplan demo folder" in capsys.readouterr().err
    assert (precious / "thesis.tex").read_text() == "do not delete"


def test_a_failing_stage_leaves_the_output_folder_untouched(monkeypatch, tmp_path, quick_demo):
    out = tmp_path / "demo-out"
    assert main(["demo", "--out", str(out), "--no-gif"]) == 0
    before = sorted(p.name for p in out.iterdir())
    plan_before = (out / "plan.json").read_bytes()

    def broken_render(*args, **kwargs):
        raise demo.ParameterError("render broke")

    monkeypatch.setattr(demo, "render_plan", broken_render)
    assert main(["demo", "--out", str(out), "--seed", "9"]) == 2
    assert sorted(p.name for p in out.iterdir()) == before
    assert (out / "plan.json").read_bytes() == plan_before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".demo-out")]


def test_demo_placement_noise_is_an_option(capsys, tmp_path, quick_demo):
    out = tmp_path / "demo-out"
    argv = ["demo", "--out", str(out), "--no-gif", "--noise-mm", "1", "--noise-deg", "0"]
    assert main([*argv, "--trials", "2"]) == 0
    assert "standing rate        : 1.00 with placement noise 1 mm, 0 deg (2 trials)" in (
        capsys.readouterr().out
    )
    assert json.loads((out / "verify.json").read_text())["standing_rate"] == 1.0
    nominal = ["demo", "--out", str(out), "--no-gif", "--noise-mm", "0", "--noise-deg", "0"]
    assert main(nominal) == 0
    assert "standing rate" not in capsys.readouterr().out
    assert json.loads((out / "verify.json").read_text())["standing_rate"] is None
