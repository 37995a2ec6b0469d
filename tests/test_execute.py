"""Simulated execution: open loop stands where verify says the plan stands, closed loop
re-plans after every placement and records it, both deterministic with a seed."""

from __future__ import annotations

import dataclasses

import pytest

from stackplan.errors import ParameterError
from stackplan.execute import ExecuteParams, execute_plan, render_trial
from stackplan.planning.api import run_planner
from stackplan.render import RenderParams


def without_times(report) -> list[dict]:
    trials = report.to_dict()["trials"]
    for trial in trials:
        trial.pop("replan_seconds")
        for replan in trial["replans"]:
            replan.pop("seconds")
    return trials


def test_open_loop_on_a_box_stack_stands_without_noise(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.01, 0.0, -0.01])
    report = execute_plan(plan, box_set, ExecuteParams(trials=2, noise_mm=0.0, noise_deg=0.0))
    assert report.planned == 4 and report.standing_rate == 1.0 and report.mean_standing == 4.0
    assert all(t.objects == plan.object_ids and not t.replans for t in report.trials)


def test_open_loop_counts_what_stands_below_a_fall(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0, 0.08])  # the third box hangs off the second
    report = execute_plan(plan, box_set, ExecuteParams(trials=1, noise_mm=0.0, noise_deg=0.0))
    (trial,) = report.trials
    assert trial.standing == 2 and not trial.stands and trial.failed_object == "box2"
    assert report.near_rate == 1.0 and report.standing_rate == 0.0


def test_the_settled_judge_does_not_call_a_box_that_settles_back_tipped(box_set, box_stack_plan):
    """Released turned by a large rotation error, a box settles flat again: verify's judge
    (from the release pose) says it tipped, the settled judge that it stands."""
    plan = box_stack_plan([0.0, 0.0])
    params = ExecuteParams(trials=4, noise_mm=0.0, noise_deg=12.0)
    release = execute_plan(plan, box_set, params, seed=1)
    settled = execute_plan(plan, box_set, dataclasses.replace(params, judge="settled"), seed=1)
    assert "tipped" in [t.failure for t in release.trials]
    assert settled.standing_rate == 1.0 > release.standing_rate


def test_closed_loop_replans_after_each_placement_and_records_it(box_set, quick_contact):
    plan = run_planner(box_set, parameters=quick_contact, seed=1, n_objects=3)
    assert plan.count == 3
    params = ExecuteParams(trials=2, noise_mm=2.0, noise_deg=2.0, loop="closed")
    report = execute_plan(plan, box_set, params, seed=4, replan_overrides={"finalists": 3})
    assert report.replan_parameters == {**plan.parameters, "finalists": 3}
    for trial in report.trials:
        assert [r.placed for r in trial.replans] == list(range(1, trial.placed))[: plan.count - 1]
        assert trial.replan_seconds > 0 and all(r.seconds > 0 for r in trial.replans)
        assert len(set(trial.objects)) == trial.placed and set(trial.objects) <= set(
            plan.object_ids
        )
    assert report.replan_seconds > 0
    again = execute_plan(plan, box_set, params, seed=4, replan_overrides={"finalists": 3})
    assert without_times(again) == without_times(report)
    frames = render_trial(report.trials[0], box_set, RenderParams(views=1, width=64, height=96))
    assert len(frames) == len(report.trials[0].poses) == report.trials[0].placed + 1


@pytest.mark.parametrize(
    ("values", "message"),
    [({"trials": 0}, r"^trials must be"), ({"loop": "half"}, r"^loop must be 'open' or 'closed'")],
)
def test_bad_parameters_get_one_line_naming_the_parameter(values, message):
    with pytest.raises(ParameterError, match=message):
        ExecuteParams(**values)
