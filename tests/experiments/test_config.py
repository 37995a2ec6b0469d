"""Sweep configuration: the ready-made grids, overrides, and one-line errors naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from stackplan.errors import ConfigError
from stackplan.experiments.config import (
    SweepConfig,
    load_config,
    parse_assignment,
    parse_value,
    ready_made_configs,
    with_overrides,
)
from stackplan.experiments.runner import check_planners

BENCHMARK_CONFIGS = Path(__file__).parents[2] / "benchmarks" / "stones"


def test_ready_made_configs_hold_the_papers_grids():
    assert {"fig3", "fig4"} <= set(ready_made_configs())
    fig3 = load_config("fig3")
    assert fig3.grid == (("n_samples", (5, 10, 20, 30)),)
    assert fig3.n_objects == 10 and fig3.repeats == 10
    assert [c["n_samples"] for c in fig3.cells()] == [5, 10, 20, 30]
    assert all(c["n_objects"] == 10 for c in fig3.cells())
    fig4 = load_config("fig4")
    assert fig4.grid == (("n_objects", (5, 10, 15, 25)),)
    assert fig4.planners[0].name == "greedy"
    assert fig4.planners[0].parameters == {"n_samples": 10}
    assert fig4.repeats == 10


def test_the_benchmarks_sweep_configs_load_and_name_planners_with_their_parameters():
    paths = sorted(BENCHMARK_CONFIGS.glob("*.toml"))
    assert len(paths) >= 5
    for path in paths:
        config = load_config(path)
        assert config.planners, path.name
        check_planners(config)  # as a sweep does first: an unknown name or parameter raises


def test_a_relative_objects_path_resolves_from_the_config_folder(tmp_path):
    path = tmp_path / "cfg" / "mine.toml"
    path.parent.mkdir()
    path.write_text('[sweep]\nobjects = "../rocks"\n[grid]\nn_objects = [2, 3]\n')
    config = load_config(path)
    assert config.objects == str((tmp_path / "rocks").resolve())
    assert config.name == "mine"
    assert config.cells() == [{"n_objects": 2}, {"n_objects": 3}]


GOOD = '[sweep]\nobjects = "demo"\nn_objects = 3\n[grid]\nn_samples = [1, 2]\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[sweep\nobjects = 1", r"malformed TOML"),
        ("[grid]\nn_samples = [1]\n", r"missing table \[sweep\]"),
        ("[sweep]\nrepeats = 2\n", r"sweep\.objects is required"),
        ('[sweep]\nobjects = "demo"\nrepeat = 3\n', r"sweep\.repeat: unknown key"),
        ('[sweep]\nobjects = "demo"\nrepeats = "ten"\n', r"sweep\.repeats: expected an integer"),
        ('[sweep]\nobjects = "demo"\nrepeats = 0\n', r"sweep\.repeats: must be >= 1"),
        ('[sweep]\nobjects = "demo"\nbase_seed = 1.5\n', r"sweep\.base_seed: expected an integer"),
        ('[sweep]\nobjects = "demo"\n[grid]\nn_samples = []\n', r"grid\.n_samples: list at least"),
        ('[sweep]\nobjects = "demo"\n[grid]\nn_samples = [1, 1]\n', r"grid\.n_samples\[1\]: dup"),
        ('[sweep]\nobjects = "demo"\n[grid]\nn_samples = [1, {a = 1}]\n', r"grid\.n_samples\[1\]"),
        ('[sweep]\nobjects = "demo"\n[grid]\nn_objects = [2, 0]\n', r"grid\.n_objects\[1\]: must"),
        (
            '[sweep]\nobjects = "demo"\nn_objects = 3\n[grid]\nn_objects = [2]\n',
            r"sweep\.n_objects: n_objects is also a grid axis",
        ),
        ('[sweep]\nobjects = "demo"\n[[planners]]\nlabel = "x"\n', r"planners\[0\]\.name is req"),
        (
            '[sweep]\nobjects = "demo"\n[[planners]]\nname = "greedy"\nspeed = 1\n',
            r"planners\[0\]\.speed: unknown key",
        ),
        (
            'planners = ["greedy", "greedy"]\n[sweep]\nobjects = "demo"\n',
            r"planners\[1\]\.label: duplicate planner label 'greedy'",
        ),
        (
            '[sweep]\nobjects = "demo"\n[[planners]]\nname = "greedy"\nparameters = {n_samples = 2}'
            "\n[grid]\nn_samples = [1, 2]\n",
            r"planners\[0\]\.parameters\.n_samples: also a grid axis",
        ),
        (
            '[sweep]\nobjects = "demo"\n[simulation]\ntime_step_s = "x"\n',
            r"simulation\.time_step_s",
        ),
        (
            '[sweep]\nobjects = "demo"\n[simulation]\ngravity = 9.8\n',
            r"simulation\.gravity: unknown",
        ),
        ('[sweep]\nobjects = "demo"\n[simulation]\ntime_step_s = 5.0\n', r"simulation: time_step"),
        ('[sweep]\nobjects = "demo"\nplanners = ["greedy"]\n', r"sweep\.planners: unknown key"),
        ('[sweep]\nobjects = "demo"\n[grid]\n', None),
    ],
)
def test_a_malformed_config_names_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    if message is None:  # an empty grid is one cell, not an error
        assert load_config(path).cells() == [{"n_objects": None}]
        return
    with pytest.raises(ConfigError, match=message) as info:
        load_config(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


def test_verify_parameters_are_checked_by_key(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text('[sweep]\nobjects = "demo"\n[verify]\nnoise_mm = 2\ntrials = 3\n')
    params = load_config(path).verify_params()
    assert params.noise_mm == 2.0 and params.trials == 3
    path.write_text('[sweep]\nobjects = "demo"\n[verify]\nnoise = 2\n')
    with pytest.raises(ConfigError, match=r"verify\.noise: unknown key"):
        load_config(path).verify_params()
    path.write_text('[sweep]\nobjects = "demo"\n[verify]\ndefinition = "exact"\n')
    with pytest.raises(ConfigError, match=r"verify\.definition: expected one of"):
        load_config(path).verify_params()


def test_an_unknown_config_name_lists_the_ready_made_ones():
    with pytest.raises(ConfigError, match=r"no such config file.*fig3"):
        load_config("fig9")


def test_flags_override_the_config(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(GOOD)
    config = with_overrides(
        load_config(path),
        grid={"n_objects": [2, 4]},
        planners=["fast=greedy", "greedy"],
        parameters={"lambda_steps": 100},
        repeats=2,
        base_seed=7,
    )
    assert config.n_objects is None
    assert config.axes == ("n_samples", "n_objects")  # an added axis comes last
    assert config.cells() == [
        {"n_objects": 2, "n_samples": 1},
        {"n_objects": 4, "n_samples": 1},
        {"n_objects": 2, "n_samples": 2},
        {"n_objects": 4, "n_samples": 2},
    ]
    assert [(p.label, p.name) for p in config.planners] == [
        ("fast", "greedy"),
        ("greedy", "greedy"),
    ]
    assert all(p.parameters == {"lambda_steps": 100} for p in config.planners)
    assert (config.repeats, config.base_seed) == (2, 7)
    # --n-objects replaces an n_objects axis
    fixed = with_overrides(config, n_objects=3)
    assert fixed.axes == ("n_samples",) and fixed.n_objects == 3


def test_flag_values_parse_as_toml_literals():
    assert parse_value("10") == 10
    assert parse_value("0.5") == 0.5
    assert parse_value("true") is True
    assert parse_value("so3") == "so3"
    assert parse_assignment("n_samples=5,10", flag="--grid") == ("n_samples", [5, 10])
    with pytest.raises(ConfigError, match=r"--grid 'n_samples': expected KEY=VALUE"):
        parse_assignment("n_samples", flag="--grid")


def test_config_round_trips_through_its_dict(tmp_path):
    config = SweepConfig(name="x", objects="demo", grid=(("n_samples", (1, 2)),), n_objects=2)
    data = config.to_dict()
    assert data["grid"] == {"n_samples": [1, 2]}
    assert data["sweep"]["n_objects"] == 2


def test_the_experiment_command_reports_a_bad_config_in_one_line(tmp_path, capsys):
    from stackplan.cli.main import main

    path = tmp_path / "bad.toml"
    path.write_text('[sweep]\nobjects = "demo"\nrepeats = -1\n')
    assert main(["experiment", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"stackplan: error: {path}: sweep.repeats: must be >= 1, got -1"
    assert main(["experiment", "--grid", "n_samples"]) == 2
    assert "give a config file or --objects" in capsys.readouterr().err


def test_the_ray_executor_without_ray_says_how_to_install_it(monkeypatch):
    import sys

    from stackplan.errors import ParameterError
    from stackplan.experiments.executors import make_executor

    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed
    with pytest.raises(ParameterError, match=r"needs Ray: pip install 'stackplan\[ray\]'"):
        make_executor("ray")
    with pytest.raises(ParameterError, match="unknown executor 'dask'"):
        make_executor("dask")
