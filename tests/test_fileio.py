import json
import os
import stat

import pytest

from stackplan.errors import InputFileError
from stackplan.fileio import atomic_directory, atomic_write_json, read_json


def test_atomic_write_leaves_ordinary_permissions_and_no_temporaries(tmp_path):
    path = atomic_write_json(tmp_path / "out" / "a.json", {"x": 1})
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert json.loads(path.read_text()) == {"x": 1}
    assert [p.name for p in path.parent.iterdir()] == ["a.json"]


def test_interrupted_atomic_directory_keeps_the_old_one(tmp_path):
    target = tmp_path / "set"
    with atomic_directory(target) as tmp:
        (tmp / "a.txt").write_text("first")
    with pytest.raises(KeyboardInterrupt), atomic_directory(target) as tmp:
        (tmp / "a.txt").write_text("second, half-written")
        raise KeyboardInterrupt
    assert (target / "a.txt").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "not found"), ("", "is empty"), ("{oops", r"malformed thing \(line 1")],
)
def test_read_json_errors_name_the_file(tmp_path, content, message):
    path = tmp_path / "x.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(InputFileError, match=rf"x.json: .*{message}"):
        read_json(path, what="thing")
