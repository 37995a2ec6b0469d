"""The plan file: a planner's plan round-trips, malformed files get their one-line messages."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stackplan.errors import InputFileError, PlanFileError
from stackplan.planfile import (
    PLAN_FORMAT,
    PLAN_VERSION,
    Plan,
    load_plan,
    load_plan_objects,
    save_plan,
)
from stackplan.planning.api import run_planner
from stackplan.planning.stack import iter_levels

FAST = {"lambda_steps": 120, "valid_max_steps": 480, "cost_steps": 120, "n_samples": 2}


@pytest.fixture
def planned(box_set):
    return run_planner(box_set, planner="greedy", parameters=FAST, seed=1, n_objects=3)


@pytest.fixture
def plan_file(planned, tmp_path):
    return save_plan(planned, tmp_path / "plan.json")


def test_plan_round_trips(planned, plan_file):
    loaded = load_plan(plan_file)
    assert loaded.to_dict() == planned.to_dict()
    assert loaded.count == planned.count >= 1
    for a, b in zip(loaded.placements, planned.placements, strict=True):
        assert np.array_equal(a.pose.position, b.pose.position)
        # bit for bit: a plan read back is the plan that was verified
        assert np.array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)
        assert a.cost == b.cost and a.extra == b.extra


def test_a_plan_read_back_is_the_plan_bit_for_bit(planned, tmp_path, renormalised_quaternions):
    """Quaternions that a second normalisation would move come back as they were saved."""
    import dataclasses

    from stackplan.physics import Pose

    placements = tuple(
        dataclasses.replace(p, pose=Pose.stored(p.pose.position, q))
        for p, q in zip(planned.placements, renormalised_quaternions, strict=False)
    )
    plan = dataclasses.replace(planned, placements=placements)
    loaded = load_plan(save_plan(plan, tmp_path / "plan.json"))
    for a, b in zip(loaded.placements, plan.placements, strict=True):
        assert np.array_equal(a.pose.quaternion_xyzw, b.pose.quaternion_xyzw)


def test_plan_file_holds_what_a_motion_planner_needs(planned, plan_file):
    data = json.loads(plan_file.read_text())
    assert (data["format"], data["version"]) == (PLAN_FORMAT, PLAN_VERSION)
    assert data["seed"] == 1 and data["planner"]["name"] == "greedy"
    assert data["planner"]["parameters"]["n_samples"] == 2
    assert data["planner"]["parameters"]["beta1"] == 100.0
    assert data["simulation"]["gravity_m_s2"] == 9.81
    assert data["objects"]["manifest_sha256"] == planned.manifest_sha256
    assert {o["id"] for o in data["objects"]["objects"]} == set(planned.object_hashes)
    assert data["tower"] == {
        "count": planned.count,
        "height_m": planned.height_m,
        "planning_seconds": planned.planning_seconds,
    }
    for index, step in enumerate(data["steps"]):
        assert step["index"] == index
        assert set(step) >= {
            "object",
            "position",
            "quaternion_xyzw",
            "euler_xyz",
            "cost",
            "support_area_m2",
            "kinetic_energy_j",
        }
        assert len(step["position"]) == 3 and len(step["quaternion_xyzw"]) == 4
        assert np.isfinite(step["cost"])
        # the support polygon the next object was dropped on is recorded with each step
        assert step["extra"]["support_polygon"]["area_m2"] == pytest.approx(step["support_area_m2"])


def test_loaded_plan_rebuilds_the_stack_it_describes(planned, plan_file):
    loaded = load_plan(plan_file)
    _, objects = load_plan_objects(loaded)
    levels = list(iter_levels(objects, loaded.placements))
    assert [lv.obj.id for lv in levels] == list(loaded.object_ids)
    for level, placement in zip(levels, loaded.placements, strict=True):
        assert level.support.area_m2 == pytest.approx(placement.support_area_m2)


def _mutate(plan_file, change):
    data = json.loads(plan_file.read_text())
    change(data)
    plan_file.write_text(json.dumps(data))
    return plan_file


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(format="other"), r"not a stackplan plan \(format is 'other'\)"),
        (lambda d: d.update(version=99), r"unsupported plan version 99 \(expected 1\)"),
        (lambda d: d.pop("steps"), r"missing key 'steps'"),
        (lambda d: d.update(status="bored"), r"unknown status 'bored'"),
        (lambda d: d["steps"][0].pop("position"), r"steps\[0\] is missing 'position'"),
        (
            lambda d: d["steps"][0].update(quaternion_xyzw=[0, 0, 0, 0]),
            r"steps\[0\]: bad pose \(quaternion_xyzw must not be zero\)",
        ),
        (
            lambda d: d["steps"][0].update(position=[0, "x", 0]),
            r"steps\[0\]: bad pose",
        ),
        (
            lambda d: d["steps"][0].update(cost="cheap"),
            r"steps\[0\]\.cost must be a number, got 'cheap'",
        ),
        (lambda d: d["tower"].update(count=7), r"tower\.count is 7 but the plan has \d+ steps"),
        (
            lambda d: d["steps"].append(dict(d["steps"][0])),
            r"steps\[\d+\]: object '\w+' is placed twice",
        ),
        (lambda d: d.update(objects=[]), r"'objects' must hold a list 'objects'"),
    ],
)
def test_malformed_plan_gets_its_message(plan_file, change, message):
    _mutate(plan_file, change)
    with pytest.raises(PlanFileError, match=message) as info:
        load_plan(plan_file)
    assert str(plan_file) in str(info.value)
    assert "\n" not in str(info.value)


def test_not_a_plan_file(tmp_path):
    with pytest.raises(InputFileError, match=r"plan file not found"):
        load_plan(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "stackplan.plan", ')
    with pytest.raises(InputFileError, match=r"broken.json: malformed plan file \(line 1"):
        load_plan(broken)
    listing = tmp_path / "list.json"
    listing.write_text("[1, 2]")
    with pytest.raises(PlanFileError, match=r"a plan file must hold a JSON object"):
        load_plan(listing)


def test_plan_of_a_changed_object_is_refused(planned, plan_file):
    loaded = load_plan(plan_file)
    first = loaded.placements[0].object_id
    data = json.loads(plan_file.read_text())
    for entry in data["objects"]["objects"]:
        if entry["id"] == first:
            entry["sha256"] = "0" * 64
    changed = Plan.from_dict(data, source=str(plan_file))
    with pytest.raises(PlanFileError, match=rf"object '{first}' changed since the plan was made"):
        load_plan_objects(changed)
