"""The results file: appended per run, a torn last line tolerated and cut, one writer at a time."""

from __future__ import annotations

import json

import pytest

from stackplan.errors import InputFileError
from stackplan.experiments.results import ResultsWriter, RunRecord, read_results


def test_records_round_trip(tmp_path, make_record):
    path = tmp_path / "r.jsonl"
    records = [make_record(repeat=i, count=i, standing_rate=0.5 if i else None) for i in range(3)]
    with ResultsWriter(path) as writer:
        assert writer.records == []
        for record in records:
            writer.append(record)
    assert read_results(path) == records
    lines = path.read_text().splitlines()
    assert len(lines) == 3
    first = json.loads(lines[0])
    for key in (
        "cell",
        "planner",
        "seed",
        "objects",
        "count",
        "height_m",
        "stands",
        "planning_seconds",
        "version",
    ):
        assert key in first
    assert RunRecord.from_dict(first) == records[0]


def test_a_torn_last_line_is_ignored_then_cut_on_resume(tmp_path, make_record):
    path = tmp_path / "r.jsonl"
    whole = [make_record(repeat=i) for i in range(2)]
    torn = make_record(repeat=2).to_line()[:37]  # a kill in the middle of a write
    path.write_text(whole[0].to_line() + whole[1].to_line() + torn)
    assert read_results(path) == whole  # the reader leaves the file alone
    assert path.read_text().endswith(torn)
    with ResultsWriter(path) as writer:
        assert writer.records == whole
        writer.append(make_record(repeat=2))
    assert [r.repeat for r in read_results(path)] == [0, 1, 2]
    assert all(json.loads(line) for line in path.read_text().splitlines())


def test_a_last_line_without_newline_is_kept(tmp_path, make_record):
    path = tmp_path / "r.jsonl"
    path.write_text(make_record(repeat=0).to_line().rstrip("\n"))
    with ResultsWriter(path) as writer:
        writer.append(make_record(repeat=1))
    assert [r.repeat for r in read_results(path)] == [0, 1]


def test_a_bad_line_in_the_middle_is_an_error_naming_it(tmp_path, make_record):
    path = tmp_path / "r.jsonl"
    path.write_text(make_record().to_line() + "{not json\n" + make_record(repeat=1).to_line())
    with pytest.raises(InputFileError, match=r"r\.jsonl:2: malformed results line"):
        read_results(path)
    data = make_record().to_dict()
    del data["stands"]
    path.write_text(json.dumps(data) + "\n" + make_record(repeat=1).to_line())
    with pytest.raises(InputFileError, match=r"r\.jsonl:1: missing key 'stands'"):
        ResultsWriter(path)


def test_two_writers_cannot_share_a_results_file(tmp_path):
    path = tmp_path / "r.jsonl"
    with ResultsWriter(path):
        with pytest.raises(InputFileError, match="another sweep is writing"):
            ResultsWriter(path)
    with ResultsWriter(path):  # released on close
        pass


def test_missing_results_file(tmp_path):
    with pytest.raises(InputFileError, match="results file not found"):
        read_results(tmp_path / "none.jsonl")


def test_overwrite_empties_the_file_under_the_lock(tmp_path, make_record):
    path = tmp_path / "r.jsonl"
    with ResultsWriter(path) as writer:
        writer.append(make_record())
    with ResultsWriter(path, truncate=True) as writer:
        assert writer.records == []
        writer.append(make_record(repeat=5))
    assert [r.repeat for r in read_results(path)] == [5]
    with ResultsWriter(path):
        with pytest.raises(InputFileError, match="another sweep is writing"):
            ResultsWriter(path, truncate=True)
    assert len(read_results(path)) == 1


def test_records_written_before_optional_fields_existed_still_load(make_record):
    data = make_record().to_dict()
    for key in ("plan_file", "cpu_seconds", "extra"):
        del data[key]
    record = RunRecord.from_dict(data)
    assert record.cpu_seconds is None and record.plan_file is None
