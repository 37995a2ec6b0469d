"""``stackplan replan`` and ``stackplan execute`` from the command line."""

from __future__ import annotations

import json

import numpy as np

from stackplan.cli.main import main
from stackplan.observation import observations_of, save_observation
from stackplan.planfile import load_plan, save_plan
from stackplan.planning.api import run_planner


def _params(quick_contact) -> list[str]:
    return [f"--param={key}={value}" for key, value in quick_contact.items()]


def test_replan_continues_a_plan_and_verify_builds_the_result(
    box_set, tmp_path, capsys, quick_contact
):
    plan = run_planner(box_set, parameters=quick_contact, seed=2, n_objects=3)
    plan_path = save_plan(plan, tmp_path / "plan.json")
    observed = save_observation(observations_of(plan.placements[:1]), tmp_path / "obs.json")
    out = tmp_path / "new.json"
    argv = ["replan", str(box_set.root), "--observed", str(observed), "--plan", str(plan_path)]
    assert main([*argv, "--out", str(out), *_params(quick_contact)]) == 0
    new = load_plan(out)
    assert new.object_ids == plan.object_ids and new.seed == plan.seed
    assert [bool(p.extra.get("observed")) for p in new.placements] == [True, False, False]
    assert new.extra["observation"] == str(observed)
    captured = capsys.readouterr()
    assert f"wrote {out}: 1 observed + 2 planned of 2 remaining" in captured.out
    assert "\r" not in captured.err  # no progress bar frames when stderr is not a terminal
    assert main(["verify", str(out), "--check"]) == 0
    assert main([*argv, "--out", str(out)]) == 2  # exists without --overwrite


def test_a_plan_with_parameters_the_planner_no_longer_has_is_named(
    box_set, tmp_path, capsys, quick_contact
):
    plan = run_planner(box_set, parameters=quick_contact, seed=2, n_objects=3)
    data = plan.to_dict()
    data["planner"]["parameters"]["beam"] = 2  # a parameter of an older version
    plan_path = tmp_path / "old.json"
    plan_path.write_text(json.dumps(data))
    observed = save_observation(observations_of(plan.placements[:1]), tmp_path / "obs.json")
    out = tmp_path / "new.json"
    argv = ["replan", str(box_set.root), "--observed", str(observed), "--plan", str(plan_path)]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"stackplan: error: {plan_path}: its planner parameters do not fit")
    assert "beam" in err and err.count("\n") == 1 and not out.exists()
    # open loop never re-plans: the old plan still executes; closed loop is refused the same way
    assert main(["execute", str(plan_path), "--trials", "1"]) == 0
    capsys.readouterr()
    assert main(["execute", str(plan_path), "--trials", "1", "--loop", "closed"]) == 2
    assert f"{plan_path}: its planner parameters do not fit" in capsys.readouterr().err


#: A box turned 10 degrees about z: Bullet keeps only two contact points of a box flat on the
#: ground square to the axes, and the planner's support polygon would be a line.
TURNED = [0.0, 0.0, float(np.sin(np.radians(5))), float(np.cos(np.radians(5)))]


def test_replan_with_remaining_objects(box_set, tmp_path, quick_contact):
    observed = tmp_path / "obs.json"
    observed.write_text(
        json.dumps(
            {
                "format": "stackplan.observation",
                "version": 1,
                "objects": [
                    {
                        "object": "box3",
                        "position": [0.0, 0.0, 0.025],
                        "quaternion_xyzw": TURNED,
                    }
                ],
            }
        )
    )
    out = tmp_path / "new.json"
    argv = ["replan", str(box_set.root), "--observed", str(observed), "--remaining", "box1,box2"]
    assert main([*argv, "--out", str(out), "--no-progress", *_params(quick_contact)]) == 0
    new = load_plan(out)
    assert new.object_ids[0] == "box3" and set(new.object_ids[1:]) == {"box1", "box2"}
    assert new.extra["objects_considered"] == ["box3", "box1", "box2"]


def test_a_malformed_or_inconsistent_observation_is_one_line_naming_the_file(
    box_set, tmp_path, capsys
):
    observed = tmp_path / "obs.json"
    out = tmp_path / "new.json"
    argv = ["replan", str(box_set.root), "--observed", str(observed), "--out", str(out)]
    bad = {"format": "stackplan.observation", "version": 1, "objects": [{"object": "box0"}]}
    observed.write_text(json.dumps(bad))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"stackplan: error: {observed}: objects[0] is missing 'position'\n"
    out.write_text("{}")  # an existing output is reported only once the inputs are good
    assert main(argv) == 2
    assert "objects[0] is missing 'position'" in capsys.readouterr().err
    observed.write_text(json.dumps({**bad, "objects": []}))
    assert main([*argv, "--param", "no_such=1"]) == 2
    assert "no_such" in capsys.readouterr().err
    out.unlink()
    sunk = {"object": "box0", "position": [0, 0, 0.01], "quaternion_xyzw": [0, 0, 0, 1]}
    observed.write_text(json.dumps({**bad, "objects": [sunk]}))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"stackplan: error: {observed}: objects[0] (box0) lies ")
    assert err.count("\n") == 1 and not out.exists()


def test_execute_reports_trials_and_writes_a_gif(box_stack_plan, tmp_path, capsys):
    plan_path = save_plan(box_stack_plan([0.0, 0.0, 0.0]), tmp_path / "plan.json")
    gif = tmp_path / "trial.gif"
    argv = ["execute", str(plan_path), "--trials", "2", "--noise-mm", "0", "--noise-deg", "0"]
    assert main([*argv, "--json", "--gif", str(gif), "--seed", "3"]) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err  # no progress bar frames when stderr is not a terminal
    report = json.loads(captured.out)
    assert report["format"] == "stackplan.execute" and report["seed"] == 3
    assert report["standing_rate"] == 1.0 and report["mean_standing"] == 3.0
    assert report["parameters"]["loop"] == "open" and len(report["trials"]) == 2
    assert gif.read_bytes()[:6] == b"GIF89a"
