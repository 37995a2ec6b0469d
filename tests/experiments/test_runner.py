"""Sweeps end to end on tiny box sets: pool and Ray agree, interrupted sweeps resume exactly."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import shutil

import pytest
import trimesh

from stackplan.assets import write_convex_set
from stackplan.errors import ConfigError
from stackplan.experiments.config import PlannerEntry, SweepConfig
from stackplan.experiments.executors import PoolExecutor, RayExecutor, SerialExecutor
from stackplan.experiments.results import read_results
from stackplan.experiments.runner import RunFailedError, run_sweep
from stackplan.planfile import load_plan
from stackplan.planning.paper import GreedyPlanner

#: Small planner settings so that a run takes a fraction of a second.
FAST = {"n_samples": 2, "lambda_steps": 120, "valid_max_steps": 400, "cost_steps": 60}
VERIFY = {"settle_s": 0.3, "hold_s": 0.5}
TIMING = (
    "planning_seconds",
    "verify_seconds",
    "wall_seconds",
    "cpu_seconds",
    "worker",
    "finished_at",
)


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory):
    """Five boxes of decreasing size (so the drawn subset matters)."""
    root = tmp_path_factory.mktemp("tiny") / "boxes"
    meshes = {
        f"box{i}": trimesh.creation.box([0.12 - 0.01 * i, 0.10 - 0.01 * i, 0.04]) for i in range(5)
    }
    return write_convex_set(root, meshes)


def tiny_config(root, **changes) -> SweepConfig:
    """2 cells (n_objects 2 and 3) x 2 repeats of the greedy planner."""
    config = SweepConfig(
        name="tiny",
        objects=str(root),
        planners=(PlannerEntry("greedy", "greedy", FAST),),
        grid=(("n_objects", (2, 3)),),
        repeats=2,
        verify=VERIFY,
    )
    return dataclasses.replace(config, **changes)


def comparable(records) -> list[dict]:
    """Records without their timings, ordered by run key."""
    rows = [{k: v for k, v in r.to_dict().items() if k not in TIMING} for r in records]
    return sorted(rows, key=lambda row: row["run_key"])


@pytest.fixture(scope="module")
def pool_sweep(tiny_set, tmp_path_factory):
    path = tmp_path_factory.mktemp("pool") / "tiny.jsonl"
    return run_sweep(tiny_config(tiny_set), results_path=path, executor=PoolExecutor(2))


def test_the_pool_sweep_records_every_run_once(pool_sweep, tiny_set):
    summary = pool_sweep
    assert (summary.total, summary.ran, summary.skipped, summary.failures) == (4, 4, 0, ())
    records = read_results(summary.results_path)
    assert sorted(r.run_key for r in records) == sorted(r.run_key for r in summary.records)
    assert len({r.run_key for r in records}) == 4
    for record in records:
        assert record.cell["n_objects"] == len(record.objects)
        assert set(record.placed) <= set(record.objects)
        assert 1 <= record.count <= len(record.objects)
        assert record.height_m > 0 and record.planning_seconds > 0 and record.cpu_seconds > 0
        assert record.parameters == FAST
        assert (record.extra["verify_failures"] == []) == record.stands
        plan = load_plan(summary.results_path.parent / record.plan_file)
        assert plan.seed == record.seed and plan.object_ids == record.placed
    # the same repeat of two cells draws from the same base seed but not the same seeds
    assert len({r.seed for r in records}) == 4
    line = json.loads(summary.results_path.read_text().splitlines()[0])
    assert {
        "cell",
        "planner",
        "seed",
        "objects",
        "count",
        "height_m",
        "stands",
        "planning_seconds",
        "version",
    } <= set(line)


def test_ray_gives_the_pool_results(pool_sweep, tiny_set, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    path = tmp_path / "tiny.jsonl"
    try:
        summary = run_sweep(tiny_config(tiny_set), results_path=path, executor=RayExecutor())
        assert ray.is_initialized()  # a Ray the caller started is left running
    finally:
        ray.shutdown()
    assert summary.executor == "ray" and summary.ran == 4
    records = read_results(path)
    assert comparable(records) == comparable(pool_sweep.records)
    for record in records:  # the very same poses, not only the same counts
        mine = load_plan(path.parent / record.plan_file)
        theirs = load_plan(pool_sweep.results_path.parent / record.plan_file)
        assert [p.pose.to_dict() for p in mine.placements] == [
            p.pose.to_dict() for p in theirs.placements
        ]


def test_an_interrupted_sweep_resumes_with_one_record_per_run(pool_sweep, tiny_set, tmp_path):
    path = tmp_path / "tiny.jsonl"

    def stop_after_first(state):
        if state.done == 1:
            raise KeyboardInterrupt  # as Ctrl-C or `kill` after the first finished run

    with pytest.raises(KeyboardInterrupt):
        run_sweep(
            tiny_config(tiny_set),
            results_path=path,
            executor=PoolExecutor(2),
            progress=stop_after_first,
        )
    assert multiprocessing.active_children() == []  # the running worker was stopped, not awaited
    assert len(read_results(path)) == 1
    # and a kill in the middle of writing the next record
    with path.open("a") as handle:
        handle.write('{"schema": 1, "run_key": "greedy/{\\"n_objects\\":3}/0", "fing')
    summary = run_sweep(tiny_config(tiny_set), results_path=path, executor=SerialExecutor())
    assert (summary.skipped, summary.ran) == (1, 3)
    records = read_results(path)
    assert len(records) == 4 and len({r.run_key for r in records}) == 4
    assert comparable(records) == comparable(pool_sweep.records)
    again = run_sweep(tiny_config(tiny_set), results_path=path, executor=SerialExecutor())
    assert (again.skipped, again.ran) == (4, 0)
    assert len(read_results(path)) == 4


def test_resuming_with_other_settings_is_refused(pool_sweep, tiny_set, tmp_path):
    path = tmp_path / "tiny.jsonl"
    shutil.copy(pool_sweep.results_path, path)
    with pytest.raises(ConfigError, match=r"was recorded with other settings \(base_seed"):
        run_sweep(tiny_config(tiny_set, base_seed=1), results_path=path, executor=SerialExecutor())
    # more repeats extend the sweep: the finished runs are kept, only the new ones run
    summary = run_sweep(
        tiny_config(tiny_set, repeats=3),
        results_path=path,
        executor=SerialExecutor(),
        save_plans=False,
    )
    assert (summary.skipped, summary.ran) == (4, 2)


def test_resuming_after_a_planner_default_changed_is_refused(
    pool_sweep, tiny_set, tmp_path, monkeypatch
):
    """The settings a run is known by include the planner's defaults, not only the
    parameters the sweep names: results of an older default are not passed off as new."""
    from stackplan.planning import paper

    path = tmp_path / "tiny.jsonl"
    shutil.copy(pool_sweep.results_path, path)
    greedy = paper.make
    monkeypatch.setattr(
        paper,
        "make",
        lambda *, simulation=None, **p: greedy(simulation=simulation, **{"beta2": 6.0, **p}),
    )
    with pytest.raises(ConfigError, match=r"other settings \(.*the planner's defaults\)"):
        run_sweep(tiny_config(tiny_set), results_path=path, executor=SerialExecutor())
    monkeypatch.setattr(paper, "make", greedy)
    again = run_sweep(tiny_config(tiny_set), results_path=path, executor=SerialExecutor())
    assert (again.skipped, again.ran) == (4, 0)


class Explodes(GreedyPlanner):
    """The paper's planner, except that it fails on three objects."""

    def plan(self, objects, *, rng, progress=None):
        if len(objects) == 3:
            raise RuntimeError("boom")
        return super().plan(objects, rng=rng, progress=progress)


def make_explodes(*, simulation=None, **parameters):
    return Explodes(simulation=simulation)


def test_a_failed_run_stops_the_sweep_and_keeps_the_finished_ones(tiny_set, tmp_path, monkeypatch):
    from stackplan.planning import registry

    planners = {**registry.PLANNERS, "explodes": f"{__name__}:make_explodes"}
    monkeypatch.setattr(registry, "PLANNERS", planners)
    config = tiny_config(tiny_set, planners=(PlannerEntry("explodes", "explodes"),))
    path = tmp_path / "fail.jsonl"
    with pytest.raises(
        RunFailedError, match=r"run explodes/\{\"n_objects\":3\}/0 failed \(RuntimeError: boom\)"
    ):
        run_sweep(config, results_path=path, executor=SerialExecutor(), save_plans=False)
    assert [r.cell["n_objects"] for r in read_results(path)] == [2]
    summary = run_sweep(
        config, results_path=path, executor=SerialExecutor(), save_plans=False, keep_going=True
    )
    assert (summary.skipped, summary.ran, len(summary.failures)) == (1, 1, 2)
    assert all(f.kind == "RuntimeError" and "boom" in f.traceback for f in summary.failures)
    assert len(read_results(path)) == 2


def test_a_bad_planner_parameter_fails_before_any_run(tiny_set, tmp_path):
    config = tiny_config(tiny_set, planners=(PlannerEntry("greedy", "greedy", {"samples": 3}),))
    with pytest.raises(ConfigError, match=r"planners\[0\] \(greedy\): .*samples"):
        run_sweep(config, results_path=tmp_path / "x.jsonl", executor=SerialExecutor())
    assert not (tmp_path / "x.jsonl").exists()
    with pytest.raises(ConfigError, match=r"n_objects = 6 but .* holds only 5 objects"):
        run_sweep(
            tiny_config(tiny_set, grid=(("n_objects", (6,)),)),
            results_path=tmp_path / "x.jsonl",
            executor=SerialExecutor(),
        )


def test_the_experiment_command_runs_resumes_and_reports(tiny_set, tmp_path, capsys, quick_contact):
    from stackplan.cli.main import main

    out = tmp_path / "cli.jsonl"
    flags = [
        "--objects",
        str(tiny_set),
        "--name",
        "cli",
        "--grid",
        "n_objects=2",
        "--repeats",
        "1",
        "--out",
        str(out),
        "--executor",
        "serial",
        "--no-plans",
    ]
    flags += [f"--param={k}={v}" for k, v in quick_contact.items()]  # of the default planner
    assert main(["experiment", *flags, "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "cli: 1 run on" in printed and 'todo  contact/{"n_objects":2}/0' in printed
    assert main(["experiment", *flags]) == 0
    printed = capsys.readouterr().out
    assert "1 run, 0 finished before, 1 ran now" in printed and "| contact |" in printed
    assert main(["experiment", *flags]) == 0
    assert "1 finished before, 0 ran now" in capsys.readouterr().out
    assert main(["report", str(out), "--out", str(tmp_path / "rep"), "--formats", "svg"]) == 0
    assert (tmp_path / "rep" / "density_count.svg").is_file()
    assert main(["experiment", *flags, "--address", "x:1"]) == 2
    assert "--address needs --executor ray" in capsys.readouterr().err


def test_planners_of_one_sweep_get_the_same_subsets_and_seeds(tiny_set):
    from stackplan.assets import load_object_set
    from stackplan.experiments.runner import plan_runs

    planners = (
        PlannerEntry("greedy", "greedy", FAST),
        PlannerEntry("greedy", "more", {**FAST, "n_samples": 4}),
    )
    tasks = plan_runs(tiny_config(tiny_set, planners=planners), load_object_set(tiny_set))
    assert len(tasks) == 8 and len({t.run_key for t in tasks}) == 8
    by_planner = {}
    for task in tasks:
        by_planner.setdefault(task.planner, []).append(
            (json.dumps(task.cell), task.repeat, task.object_ids, task.seed, task.verify_seed)
        )
    assert by_planner["greedy"] == by_planner["more"]
    assert len({t.fingerprint for t in tasks}) == 8
