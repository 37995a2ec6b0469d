"""Fixtures of the experiment tests: synthetic run records (no planner needed)."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from stackplan.experiments.results import RunRecord


def synthetic_record(
    *,
    planner: str = "greedy",
    cell: dict | None = None,
    repeat: int = 0,
    count: int = 2,
    height_m: float | None = None,
    stands: bool = True,
    planning_seconds: float = 1.0,
    standing_rate: float | None = None,
    sweep: str = "test",
) -> RunRecord:
    cell = cell if cell is not None else {"n_objects": 5, "n_samples": 2}
    objects = tuple(f"rock{i}" for i in range(cell.get("n_objects", 5)))
    return RunRecord(
        run_key=f"{planner}/{sorted(cell.items())}/{repeat}",
        fingerprint="f" * 20,
        sweep=sweep,
        cell=cell,
        repeat=repeat,
        planner=planner,
        planner_name=planner,
        parameters={k: v for k, v in cell.items() if k != "n_objects"},
        base_seed=0,
        seed=1000 + repeat,
        verify_seed=2000 + repeat,
        objects=objects,
        placed=objects[:count],
        count=count,
        height_m=0.05 * count if height_m is None else height_m,
        stands=stands,
        standing_rate=standing_rate,
        status="no_valid_candidate",
        planning_seconds=planning_seconds,
        verify_seconds=0.5,
        wall_seconds=planning_seconds + 0.5,
        version="test",
        worker="host:1",
        finished_at="2025-01-01T00:00:00+00:00",
    )


@pytest.fixture
def make_record() -> Callable[..., RunRecord]:
    """Build a synthetic :class:`RunRecord` (keyword overrides of its fields)."""
    return synthetic_record
