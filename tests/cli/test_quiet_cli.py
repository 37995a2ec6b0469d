"""A clean command line: no library banner, progress bars only on a terminal, pure ``--json``."""

from __future__ import annotations

import fcntl
import io
import json
import os
import pty
import struct
import termios

import pytest

from stackplan.cli.main import verbosity
from stackplan.planning.base import ProgressEvent
from stackplan.planning.progress import TqdmProgress

BANNER = "pybullet build time"


@pytest.fixture
def quick_params(quick_contact) -> list[str]:
    """The default planner's quick search as ``--param`` flags."""
    return [f"--param={key}={value}" for key, value in quick_contact.items()]


def test_plan_prints_its_result_only(stackplan_process, box_set, tmp_path, quick_params):
    out = tmp_path / "plan.json"
    done = stackplan_process("plan", box_set.root, "--out", out, "--objects", "2", *quick_params)
    assert done.returncode == 0, done.stderr
    assert BANNER not in done.stdout and BANNER not in done.stderr
    assert done.stdout.startswith(f"wrote {out}: ")
    assert done.stderr == ""  # stderr is a pipe: no progress bar, no "\r" frames


def test_the_banner_shows_as_a_debug_log_line_with_verbose(stackplan_process, tmp_path):
    done = stackplan_process("-vv", "verify", tmp_path / "none.json")
    assert done.returncode == 2
    assert f"DEBUG stackplan.physics.bullet: {BANNER}" in done.stderr
    assert BANNER not in done.stdout


def test_the_progress_bar_draws_on_a_terminal_only(stackplan_process, box_set, tmp_path):
    log = tmp_path / "stderr.log"
    args = ["plan", box_set.root, "--objects", "1", "--param", "confirm_trials=0"]
    with open(log, "w") as file:
        done = stackplan_process(*args, "--out", tmp_path / "a.json", stderr=file)
    assert done.returncode == 0 and log.read_text() == ""
    controller, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    try:
        done = stackplan_process(*args, "--out", tmp_path / "b.json", stderr=terminal)
        os.close(terminal)
        drawn = b""
        while True:
            try:
                chunk = os.read(controller, 4096)
            except OSError:  # the terminal's other end is closed: all read
                break
            if not chunk:
                break
            drawn += chunk
    finally:
        os.close(controller)
    assert done.returncode == 0
    text = drawn.decode(errors="replace")
    assert "layer 1" in text and "placed=" in text
    assert "best_cost" not in text  # the default planner reports none: no "best_cost=-"
    assert BANNER not in text


def test_verify_json_is_pure_json(stackplan_process, plan_file):
    done = stackplan_process("verify", plan_file([0.0, 0.0]), "--json", "--trials", "2")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["stands"] is True  # the whole of stdout is one JSON object
    assert done.stdout.endswith("}\n") and done.stderr == ""


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _events(progress: TqdmProgress, best_cost: float | None) -> None:
    with progress:
        for tried in (1, 2):
            progress(ProgressEvent(0, tried, 2, best_cost, placed=0))


def test_the_planner_bar_shows_a_best_cost_only_when_there_is_one():
    shown = _Terminal()
    _events(TqdmProgress(file=shown), None)
    assert "placed=0" in shown.getvalue() and "best_cost" not in shown.getvalue()
    shown = _Terminal()
    _events(TqdmProgress(file=shown), 0.25)
    assert "best_cost=0.25" in shown.getvalue()
    into_a_file = io.StringIO()
    _events(TqdmProgress(file=into_a_file), 0.25)
    assert into_a_file.getvalue() == ""
    forced_off = _Terminal()
    _events(TqdmProgress(file=forced_off, disable=True), 0.25)
    assert forced_off.getvalue() == ""


def test_verbosity_is_read_from_the_flags_before_the_subcommand():
    assert verbosity(["-vv", "plan", "objects", "-v"]) == 2
    assert verbosity(["--verbose", "verify", "p.json"]) == 1
    assert verbosity(["plan", "-v"]) == 0  # the subcommand's arguments are not looked at
    assert verbosity(["-v=3", "plan"]) == 0  # malformed: left to the full parser to report
