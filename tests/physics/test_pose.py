"""Poses: a stored unit quaternion is read back bit for bit, not normalised again."""

from __future__ import annotations

import numpy as np
import pytest

from stackplan.errors import ParameterError
from stackplan.physics import Pose


def test_a_stored_unit_quaternion_is_kept_bit_for_bit(renormalised_quaternions):
    moved = renormalised_quaternions
    assert moved  # the case exists: a plain Pose moves these
    for q in moved:
        assert np.array_equal(Pose.stored([0.1, 0.2, 0.3], q).quaternion_xyzw, q)


def test_a_stored_quaternion_far_from_unit_length_is_still_normalised():
    pose = Pose.stored([0, 0, 0], [0.0, 0.0, 0.0, 2.0])
    assert np.array_equal(pose.quaternion_xyzw, [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ParameterError, match="must not be zero"):
        Pose.stored([0, 0, 0], [0, 0, 0, 0])
