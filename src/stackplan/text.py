"""Words for messages: counts with the right plural (``1 object``, ``2 objects``)."""

from __future__ import annotations


def plural(count: int, noun: str, plural_form: str | None = None) -> str:
    """``count`` and ``noun``, the noun in the plural unless the count is one.

    >>> plural(1, "object"), plural(2, "object"), plural(0, "piece"), plural(3, "is", "are")
    ('1 object', '2 objects', '0 pieces', '3 are')
    """
    word = noun if count == 1 else (plural_form or noun + "s")
    return f"{count} {word}"
