"""Fixtures of the command-line tests: a plan file on disk and the command in a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import stackplan
from stackplan.planfile import save_plan

#: The ``src`` folder of the stackplan these tests import, first on a child process's path.
SOURCES = str(Path(stackplan.__file__).resolve().parents[1])


@pytest.fixture
def plan_file(tmp_path, box_stack_plan) -> Callable[..., Path]:
    """``plan_file([dx0, dx1, ...])``: a saved plan of boxes stacked with those x offsets."""

    def write(offsets, name="plan.json") -> Path:
        return save_plan(box_stack_plan(offsets), tmp_path / name)

    return write


@pytest.fixture
def stackplan_process() -> Callable[..., subprocess.CompletedProcess]:
    """``stackplan_process("plan", ...)``: ``python -m stackplan.cli.main ...`` in a fresh
    interpreter (so pybullet is imported anew) with stdout and stderr captured as text;
    ``stderr=`` redirects stderr instead (a file, a terminal)."""

    def run(*args, timeout: float = 180, stderr=subprocess.PIPE) -> subprocess.CompletedProcess:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (SOURCES, env.get("PYTHONPATH")) if p)
        return subprocess.run(
            [sys.executable, "-m", "stackplan.cli.main", *map(str, args)],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            timeout=timeout,
            env=env,
            check=False,
        )

    return run
