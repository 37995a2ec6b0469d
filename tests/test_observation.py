"""The observation file: round trip, one-line errors naming the file and the entry for
malformed input, and physics checks for towers that cannot be (overlaps, not standing)."""

from __future__ import annotations

import json

import pytest

from stackplan.errors import ObservationError
from stackplan.observation import (
    Observation,
    check_observation,
    load_observation,
    save_observation,
)
from stackplan.physics import Pose


def box_at(object_id: str, x: float, z: float) -> Observation:
    return Observation(object_id, Pose([x, 0.0, z], [0.0, 0.0, 0.0, 1.0]))


def entry(object_id: str = "box0", **changes) -> dict:
    return {
        "object": object_id,
        "position": [0.0, 0.0, 0.025],
        "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0],
        **changes,
    }


def write(tmp_path, data) -> str:
    path = tmp_path / "obs.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_an_observation_reads_back_as_written(box_set, tmp_path):
    observed = [box_at("box0", 0.0, 0.025), box_at("box1", 0.01, 0.075)]
    path = save_observation(observed, tmp_path / "obs.json")
    loaded = load_observation(path, box_set)
    assert [o.object_id for o in loaded] == ["box0", "box1"]
    assert loaded[1].pose.position.tolist() == [0.01, 0.0, 0.075]


@pytest.mark.parametrize(
    ("objects", "message"),
    [
        (
            [{"position": [0, 0, 0.1], "quaternion_xyzw": [0, 0, 0, 1]}],
            r"objects\[0\] is missing 'object'",
        ),
        ([entry(position=[0, 0])], r"objects\[0\] \(box0\)\.position must be a list of 3 numbers"),
        ([entry(position=[0, "a", 0])], r"objects\[0\] \(box0\)\.position must be a list"),
        (
            [entry(quaternion_xyzw=[0, 0, 0, 0.5])],
            r"quaternion_xyzw has norm 0\.5: expected a unit",
        ),
        ([entry(quaternion_xyzw=[0, 0, 1])], r"quaternion_xyzw must be a list of 4 numbers"),
        ([entry("rock9")], r"objects\[0\] \(rock9\): no object 'rock9' in the objects set"),
        ([entry(), entry()], r"objects\[1\] \(box0\): object 'box0' is observed twice"),
        ("box0", r"missing list 'objects'"),
    ],
)
def test_a_malformed_observation_gets_one_line_naming_the_file_and_entry(
    box_set, tmp_path, objects, message
):
    path = write(tmp_path, {"format": "stackplan.observation", "version": 1, "objects": objects})
    with pytest.raises(ObservationError, match=message) as caught:
        load_observation(path, box_set)
    assert str(caught.value).startswith(f"{path}: ") and "\n" not in str(caught.value)


def test_a_file_of_another_format_is_refused(box_set, tmp_path):
    path = write(tmp_path, {"format": "stackplan.plan", "version": 1, "objects": []})
    with pytest.raises(ObservationError, match="not a stackplan observation"):
        load_observation(path, box_set)


@pytest.mark.parametrize(
    ("observed", "message"),
    [
        (
            [box_at("box0", 0.0, 0.025), box_at("box1", 0.0, 0.065)],
            r"objects\[1\] \(box1\) intersects objects\[0\] \(box0\) by \d+\.\d mm "
            r"\(tolerance 3 mm\)",
        ),
        ([box_at("box0", 0.0, 0.015)], r"objects\[0\] \(box0\) lies \d+\.\d mm inside the ground"),
        (
            [box_at("box0", 0.0, 0.025), box_at("box1", 0.08, 0.075)],
            r"the observed tower does not stand: objects\[1\] \(box1\) (fell|tipped)",
        ),
    ],
)
def test_an_impossible_or_unstable_tower_is_an_error(box_set, observed, message):
    objects = [box_set.get(o.object_id) for o in observed]
    with pytest.raises(ObservationError, match=f"^obs.json: {message}"):
        check_observation(observed, objects, source="obs.json")


def test_a_tower_that_stands_passes_its_checks(box_set):
    observed = [box_at("box0", 0.0, 0.025), box_at("box1", 0.01, 0.0755)]
    check_observation(observed, [box_set.get("box0"), box_set.get("box1")])
