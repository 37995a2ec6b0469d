"""Deterministic per-run randomness: a run's subset and seeds from base seed, cell and repeat.

Every run of a sweep draws its random object subset, its planner seed and its verification seed
from one :class:`numpy.random.SeedSequence` built from the sweep's base seed (the entropy) and a
spawn key made of the cell's canonical key, hashed with SHA-256 (never Python's salted
``hash()``), and the repeat index. So a run is reproducible on its own, on any machine and in any
order, and the planners of one sweep see exactly the same subsets and seeds (the planner is not
part of the key).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stackplan.errors import ConfigError
from stackplan.text import plural


def canonical_key(cell: Mapping[str, Any]) -> str:
    """The cell as compact JSON with sorted keys: equal cells give equal keys, everywhere."""
    return json.dumps(dict(cell), sort_keys=True, separators=(",", ":"), allow_nan=False)


def stable_words(text: str) -> tuple[int, ...]:
    """(8,) uint32 words of the SHA-256 of ``text``: a hash that is the same in every process."""
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))


def run_seed_sequence(
    base_seed: int, cell: Mapping[str, Any], repeat: int
) -> np.random.SeedSequence:
    """One run's seed sequence: entropy ``base_seed``, spawn key ``(*hash(cell), repeat)``."""
    if repeat < 0:
        raise ValueError(f"repeat must be >= 0, got {repeat}")
    return np.random.SeedSequence(
        entropy=base_seed, spawn_key=(*stable_words(canonical_key(cell)), repeat)
    )


@dataclass(frozen=True)
class RunDraw:
    """What chance decides for one run.

    Attributes
    ----------
    object_ids : tuple of str
        The subset of the objects set this run plans with, in the set's order.
    seed : int
        The planner's seed (0 <= seed < 2**32).
    verify_seed : int
        Seed of the verification's placement noise.
    """

    object_ids: tuple[str, ...]
    seed: int
    verify_seed: int


def draw_run(
    base_seed: int,
    cell: Mapping[str, Any],
    repeat: int,
    object_ids: Sequence[str],
    n_objects: int,
) -> RunDraw:
    """Draw one run's subset of ``n_objects`` of ``object_ids`` and its two seeds.

    Raises
    ------
    ConfigError
        If the set holds fewer than ``n_objects`` objects.
    """
    if n_objects > len(object_ids):
        raise ConfigError(
            f"n_objects = {n_objects} but the objects set holds only "
            f"{plural(len(object_ids), 'object')}"
        )
    subset_seq, planner_seq, verify_seq = run_seed_sequence(base_seed, cell, repeat).spawn(3)
    rng = np.random.default_rng(subset_seq)
    chosen = np.sort(rng.choice(len(object_ids), size=n_objects, replace=False))
    return RunDraw(
        object_ids=tuple(object_ids[i] for i in chosen),
        seed=int(planner_seq.generate_state(1)[0]),
        verify_seed=int(verify_seq.generate_state(1)[0]),
    )
