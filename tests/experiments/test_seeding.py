"""Per-run randomness: deterministic, independent of Python's hash salt, the same for planners."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from stackplan.errors import ConfigError
from stackplan.experiments.seeding import canonical_key, draw_run, run_seed_sequence

IDS = [f"r{i}" for i in range(10)]
CELL = {"n_objects": 3, "n_samples": 5}


def test_a_run_draw_is_pinned():
    # Changing the derivation would silently break resuming old sweeps: this pins it.
    draw = draw_run(0, CELL, 0, IDS, 3)
    assert draw.object_ids == ("r2", "r5", "r9")
    assert (draw.seed, draw.verify_seed) == (2861814774, 3537492519)


def test_draws_do_not_depend_on_the_python_hash_salt():
    code = (
        "from stackplan.experiments.seeding import draw_run;"
        f"d = draw_run(0, {CELL!r}, 0, {IDS!r}, 3); print(d.object_ids, d.seed, d.verify_seed)"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = (
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    draw = draw_run(0, CELL, 0, IDS, 3)
    assert out == f"{draw.object_ids} {draw.seed} {draw.verify_seed}"


def test_cell_key_ignores_key_order():
    assert canonical_key({"b": 1, "a": 2}) == canonical_key({"a": 2, "b": 1}) == '{"a":2,"b":1}'
    first = run_seed_sequence(3, {"b": 1, "a": 2}, 4).generate_state(4)
    second = run_seed_sequence(3, {"a": 2, "b": 1}, 4).generate_state(4)
    assert (first == second).all()


def test_repeats_cells_and_base_seeds_give_different_draws():
    draws = {
        (base, ns, repeat): draw_run(base, {"n_objects": 3, "n_samples": ns}, repeat, IDS, 3)
        for base in (0, 1)
        for ns in (5, 10)
        for repeat in range(5)
    }
    seeds = [d.seed for d in draws.values()]
    assert len(set(seeds)) == len(seeds)
    subsets = {d.object_ids for d in draws.values()}
    assert len(subsets) > len(draws) // 2
    for draw in draws.values():
        assert len(set(draw.object_ids)) == 3
        assert list(draw.object_ids) == sorted(draw.object_ids, key=IDS.index)


def test_the_whole_set_is_a_valid_draw_and_too_many_is_an_error():
    assert draw_run(0, CELL, 0, IDS, 10).object_ids == tuple(IDS)
    with pytest.raises(ConfigError, match="n_objects = 11 but the objects set holds only 10"):
        draw_run(0, CELL, 0, IDS, 11)
