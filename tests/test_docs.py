"""The user docs stay true to the code: the parameter reference is the one the classes give."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import pytest

from stackplan import docgen
from stackplan.errors import ParameterError

REPO = Path(__file__).resolve().parents[1]


def test_the_parameter_reference_is_up_to_date():
    written = (REPO / docgen.DEFAULT_OUT).read_text(encoding="utf-8")
    assert written == docgen.render(), (
        f"{docgen.DEFAULT_OUT} is out of date with the parameter classes; "
        f"run `{docgen.COMMAND}` from the repository root and commit the result"
    )


def test_the_reference_lists_every_field_with_its_default():
    text = docgen.render()
    for section in docgen.SECTIONS:
        cls = section.cls()
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            if not dataclasses.is_dataclass(hints[field.name]):
                assert f"| `{field.name}` |" in text, f"{cls.__name__}.{field.name} is missing"
    # a default and its help text, as the class gives them
    assert "| `finalists` | int | `15` | candidates checked in physics per tower |" in text
    assert '| `definition` | "full" \\| "convex" | `"full"` |' in text


@dataclasses.dataclass(frozen=True)
class Undocumented:
    """Parameters of nothing."""

    size_m: float = 1.0


def test_a_field_without_help_is_an_error():
    with pytest.raises(ParameterError, match=r"Undocumented\.size_m has no help text"):
        docgen.fields_table(Undocumented)


def test_check_mode_says_the_command_when_the_file_is_stale(tmp_path, capsys):
    stale = tmp_path / "parameters.md"
    stale.write_text("# old\n", encoding="utf-8")
    assert docgen.main([str(stale), "--check"]) == 1
    assert docgen.COMMAND in capsys.readouterr().err
    assert docgen.main([str(stale)]) == 0
    assert stale.read_text(encoding="utf-8") == docgen.render()
    assert docgen.main([str(stale), "--check"]) == 0
