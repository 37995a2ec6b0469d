"""Fast paths of the candidate search against the plain numpy they replace."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan.planning.placement import _tilts, _unique_rows


def test_unique_rows_are_numpys_unique_rows_in_its_order():
    rng = np.random.default_rng(3)
    for _ in range(50):
        cells = rng.integers(-40, 40, size=(int(rng.integers(1, 300)), 2))
        fast = _unique_rows(cells)
        assert fast.dtype == cells.dtype
        assert np.array_equal(fast, np.unique(cells, axis=0))


def test_the_rocking_tilts_are_made_once_and_are_the_turns_they_stand_for():
    turns = _tilts(0.1, 4)
    assert turns is _tilts(0.1, 4) and not turns.flags.writeable
    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    assert np.allclose(turns, Rotation.from_rotvec(axes * 0.1).as_matrix(), atol=1e-15)
