"""``stackplan plan``: writes a loadable plan, refuses to overwrite, one-line errors."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import sys

import pytest

from stackplan.cli.main import main
from stackplan.cli.plan import outcome_lines
from stackplan.planfile import Status, load_plan
from stackplan.planning.registry import make_planner

#: The paper's planner with short simulations.
FAST = [
    *("--planner", "greedy"),
    *("--param", "lambda_steps=60", "--param", "valid_max_steps=240", "--param", "cost_steps=60"),
]


def _plan(box_set, out, *extra):
    return main(["plan", str(box_set.root), "--out", str(out), "--no-progress", *extra])


def test_plan_writes_a_plan_file_with_the_default_planner(box_set, tmp_path, capsys, quick_contact):
    out = tmp_path / "plan.json"
    params = [f"--param={key}={value}" for key, value in quick_contact.items()]
    assert _plan(box_set, out, "--objects", "3", "--seed", "4", *params) == 0
    plan = load_plan(out)
    assert plan.seed == 4 and plan.planner == "contact"  # the default planner
    assert len(plan.object_hashes) == 3 and plan.count >= 1
    # the parameters given, and the defaults of every other
    assert plan.parameters == make_planner("contact", quick_contact).parameters()
    printed = capsys.readouterr().out
    assert f"wrote {out}: {plan.count} of 3 objects stacked" in printed


def test_the_paper_planners_flags(box_set, tmp_path):
    out = tmp_path / "plan.json"
    assert _plan(box_set, out, *FAST, "--objects", "3", "--samples", "2", "--seed", "4") == 0
    plan = load_plan(out)
    assert plan.planner == "greedy" and plan.count >= 1
    assert plan.parameters["n_samples"] == 2 and plan.parameters["lambda_steps"] == 60
    assert plan.parameters["beta1"] == 100.0  # untouched parameters keep the paper's values


def test_same_command_gives_the_same_plan(box_set, tmp_path):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    for out in (first, second):
        assert _plan(box_set, out, *FAST, "--objects", "2", "--samples", "2", "--seed", "9") == 0
    steps = [json.loads(p.read_text())["steps"] for p in (first, second)]
    assert steps[0] == steps[1]


def test_existing_output_needs_overwrite(box_set, tmp_path, capsys):
    out = tmp_path / "plan.json"
    out.write_text("keep me")
    assert _plan(box_set, out, *FAST, "--objects", "1", "--samples", "1") == 2
    assert f"stackplan: error: {out}: exists; pass --overwrite to replace it" in (
        capsys.readouterr().err
    )
    assert out.read_text() == "keep me"
    assert _plan(box_set, out, *FAST, "--objects", "1", "--samples", "1", "--overwrite") == 0
    assert load_plan(out).count <= 1


def test_ids_and_planner_parameters(box_set, tmp_path):
    out = tmp_path / "plan.json"
    args = ["--ids", "box4,box2", "--samples", "1", "--param", "max_layers=1"]
    assert _plan(box_set, out, *FAST, *args) == 0
    plan = load_plan(out)
    assert plan.extra["objects_considered"] == ["box4", "box2"]
    assert plan.parameters["max_layers"] == 1 and plan.count == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--objects", "9"], r"n_objects must be between 1 and 5"),
        (["--ids", "box0,rock"], r"no object with id 'rock'"),
        (["--param", "colour=blue"], r"planner 'contact': .*colour"),
        (["--param", "nonsense"], r"--param 'nonsense': expected KEY=VALUE"),
        (["--sim", "time_step_s=5"], r"time_step_s must be a number in \(0, 0.1\], got 5"),
        (["--sim", "wind=3"], r"--sim wind: no such parameter \(known: .*time_step_s"),
        # --param values arrive as whatever JSON makes of them, or as text
        (["--param", "finalists=1.5"], r"finalists must be an integer >= 1, got 1.5"),
        (["--param", "noise_deg=abc"], r"noise_deg must be a number >= 0, got 'abc'"),
        # the paper's flags are the paper's planner's parameters, not the default planner's
        (["--samples", "2"], r"planner 'contact': .*n_samples"),
        ([*FAST, "--samples", "0"], r"n_samples must be an integer >= 1, got 0"),
        ([*FAST, "--param", "colour=blue"], r"planner 'greedy': .*colour"),
        ([*FAST, "--param", "max_layers=1.5"], r"max_layers must be None or an integer >= 1"),
        ([*FAST, "--param", "early_stop=1"], r"early_stop must be true or false, got 1"),
    ],
)
def test_bad_arguments_get_one_line_errors(box_set, tmp_path, capsys, args, message):
    assert _plan(box_set, tmp_path / "plan.json", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stackplan: error: ")
    assert re.search(message, err[0])
    assert not (tmp_path / "plan.json").exists()


def test_missing_objects_folder(tmp_path, capsys):
    code = main(["plan", str(tmp_path / "nowhere"), "--out", str(tmp_path / "p.json")])
    assert code == 2
    assert "nowhere: objects folder not found" in capsys.readouterr().err


def test_installed_command_runs_quietly_with_worker_processes(box_set, tmp_path):
    exe = shutil.which("stackplan")
    command = [exe] if exe else [sys.executable, "-m", "stackplan.cli.main"]
    out = tmp_path / "plan.json"
    args = ["plan", str(box_set.root), "--out", str(out), "--objects", "2", "--samples", "1"]
    result = subprocess.run(
        [*command, *args, *FAST, "--param", "workers=2"],  # spawned workers import pybullet too
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"wrote {out}")
    assert "pybullet" not in result.stdout + result.stderr
    assert result.stderr == ""  # not a terminal: no progress bar either
    assert load_plan(out).parameters["workers"] == 2


def test_parameters_and_inputs_are_checked_before_the_output(box_set, tmp_path, capsys):
    existing = tmp_path / "plan.json"
    existing.write_text("keep me")
    for args, message in [
        (["--param", "foo=1"], r"planner 'contact': .*foo"),
        (["--planner", "greedy", "--param", "foo=1"], r"planner 'greedy': .*foo"),
        (["--sim", "time_step_s=-1"], r"time_step_s must be"),
        (["--objects", "9"], r"n_objects must be between 1 and 5"),
        (["--ids", "box0,rock"], r"no object with id 'rock'"),
    ]:
        assert _plan(box_set, existing, *args) == 2
        err = capsys.readouterr().err
        assert re.search(message, err) and "exists" not in err, (args, err)
    assert main(["plan", str(tmp_path / "nowhere"), "--out", str(existing)]) == 2
    assert "objects folder not found" in capsys.readouterr().err
    assert existing.read_text() == "keep me"


def _with(plan, **changes):
    return dataclasses.replace(plan, **changes)


def test_the_result_says_why_the_search_stopped_and_how_far_it_climbed(box_stack_plan):
    one = box_stack_plan([0.0])  # 1 of the 5 boxes
    assert outcome_lines(_with(one, status=Status.NO_VALID_CANDIDATE)) == [
        "stopped: no remaining object had a placement that stands"
    ]
    assert outcome_lines(_with(one, status=Status.LIMIT_REACHED, parameters={"max_layers": 1})) == [
        "stopped: the layer limit was reached (max_layers=1)"
    ]
    searched = _with(
        one,
        status=Status.LIMIT_REACHED,
        parameters={"expansions": 12, "confirm_trials": 10, "noise_mm": 2.0, "noise_deg": 2.0},
        extra={"search": {"expansions": 12, "deepest": 3}},
    )
    assert outcome_lines(searched) == [
        "stopped: the search's budget was spent (expansions=12)",
        "searched 12 towers, up to 3 objects high; the tallest that held in its confirmations "
        "(a nominal build and 9 in 10 of 20 or more builds with 2 mm, 2 deg placement errors) "
        "has 1",
    ]
    nominal = _with(
        one, parameters={"confirm_trials": 0}, extra={"search": {"expansions": 1, "deepest": 1}}
    )
    assert outcome_lines(nominal)[1] == (
        "searched 1 tower, up to 1 object high; the tallest that held in its confirmations "
        "(a nominal build) has 1"
    )


def test_the_result_line_of_a_plan(box_set, tmp_path, capsys, quick_contact):
    params = [f"--param={key}={value}" for key, value in quick_contact.items()]
    assert _plan(box_set, tmp_path / "p.json", "--ids", "box1", *params) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"wrote {tmp_path / 'p.json'}: 1 of 1 object stacked, height ")
    assert lines[1:] == [
        "  stopped: every object was placed",
        "  searched 1 tower, up to 1 object high; the tallest that held in its confirmations "
        "(a nominal build) has 1",
    ]


@pytest.mark.parametrize("command", ["plan", "preprocess"])
def test_help_is_short(command, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert len(text.splitlines()) <= 45
    assert "docs/parameters.md" in text
    if command == "plan":
        assert "the paper's planner (--planner greedy)" in text and "--samples N" in text
        assert "lambda_steps" in text and "--lambda-steps" not in text
