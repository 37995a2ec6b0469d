"""Counts in words."""

from stackplan.text import plural


def test_plural_says_one_thing_and_many_things():
    assert plural(1, "object") == "1 object"
    assert [plural(n, "frame") for n in (0, 2)] == ["0 frames", "2 frames"]
    assert plural(1, "vertex", "vertices") == "1 vertex"
    assert plural(3, "vertex", "vertices") == "3 vertices"
