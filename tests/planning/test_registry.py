"""The planner registry: a static table of names to factories, loaded when a planner is made."""

from __future__ import annotations

import subprocess
import sys

import pytest

from stackplan.errors import ParameterError
from stackplan.planning.base import Planner
from stackplan.planning.registry import DEFAULT_PLANNER, PLANNERS, make_planner, planner_names


def test_the_names_are_sorted_and_the_default_is_one_of_them():
    assert planner_names() == ("contact", "greedy")
    assert DEFAULT_PLANNER == "contact"


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_factory_makes_its_planner_with_its_defaults(name):
    planner = make_planner(name)
    assert isinstance(planner, Planner) and planner.name == name
    assert planner.parameters() == make_planner(name, {}).parameters()


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_unknown_parameters_name_the_planner(name):
    with pytest.raises(ParameterError, match=rf"^planner '{name}': .*'bogus'"):
        make_planner(name, {"bogus": 1})


def test_an_unknown_planner_lists_the_known_ones():
    known = r"\(known: contact, greedy\)"
    with pytest.raises(ParameterError, match=rf"^unknown planner 'nope' {known}$"):
        make_planner("nope")


def test_listing_imports_no_planner_and_no_planner_imports_the_registry():
    code = (
        "import sys\n"
        "from stackplan.planning import registry\n"
        "registry.planner_names()\n"
        "print('listed', sorted(m for m in sys.modules if m.startswith('stackplan.planning.')))\n"
        "del sys.modules['stackplan.planning.registry']\n"
        "import stackplan.planning.contact, stackplan.planning.paper\n"
        "print('imported', 'stackplan.planning.registry' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    said = dict(line.split(" ", 1) for line in run.stdout.splitlines() if " " in line)
    assert "stackplan.planning.paper" not in said["listed"]
    assert "stackplan.planning.contact" not in said["listed"]
    assert said["imported"] == "False"
