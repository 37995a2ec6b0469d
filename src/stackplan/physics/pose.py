"""Rigid poses: position (metres, world frame) and quaternion in pybullet's x, y, z, w order.

Pure numpy (no pybullet), so planners and file formats can use poses without a physics world.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan.errors import ParameterError


def _check(values: Sequence[float] | np.ndarray, size: int, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be {size} finite numbers, got {values!r}")
    return array


#: How far from 1 the norm of a stored quaternion may be for :meth:`Pose.stored` to keep it
#: as it is (a quaternion that :class:`Pose` normalised is within a few units of 1e-16).
UNIT_TOLERANCE = 1e-12


@dataclass(frozen=True)
class Pose:
    """Pose of an object frame in the world frame.

    Attributes
    ----------
    position : (3,) float
        Origin of the object frame (its centre of mass), metres.
    quaternion_xyzw : (4,) float
        Unit quaternion, scalar last (pybullet's convention).
    """

    position: np.ndarray
    quaternion_xyzw: np.ndarray

    def __post_init__(self) -> None:
        position = _check(self.position, 3, "position")
        quaternion = _check(self.quaternion_xyzw, 4, "quaternion_xyzw")
        norm = float(np.linalg.norm(quaternion))
        if norm < 1e-9:
            raise ParameterError("quaternion_xyzw must not be zero")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "quaternion_xyzw", quaternion / norm)

    @classmethod
    def identity(cls) -> Pose:
        return cls(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))

    @classmethod
    def stored(cls, position: Sequence[float], quaternion_xyzw: Sequence[float]) -> Pose:
        """A pose as a file stored it, bit for bit: a quaternion already of unit length (within
        :data:`UNIT_TOLERANCE`) is kept as it is, not divided by its norm again. Dividing moves
        the last bits of some quaternions, and the build of a marginal tower can follow them,
        so a plan read back would not be quite the plan that was planned and verified."""
        pose = cls(position, quaternion_xyzw)
        quaternion = np.asarray(quaternion_xyzw, dtype=float)
        if abs(float(np.linalg.norm(quaternion)) - 1.0) <= UNIT_TOLERANCE:
            object.__setattr__(pose, "quaternion_xyzw", quaternion.copy())
        return pose

    @classmethod
    def from_rotation(cls, position: Sequence[float], rotation: Rotation) -> Pose:
        return cls(np.asarray(position, dtype=float), rotation.as_quat())

    @classmethod
    def from_euler_xyz(cls, position: Sequence[float], euler_xyz: Sequence[float]) -> Pose:
        """From extrinsic x-y-z Euler angles in radians (pybullet's ``getQuaternionFromEuler``)."""
        return cls.from_rotation(position, Rotation.from_euler("xyz", euler_xyz))

    @classmethod
    def from_matrix(cls, matrix: np.ndarray) -> Pose:
        matrix = np.asarray(matrix, dtype=float)
        return cls(matrix[:3, 3], Rotation.from_matrix(matrix[:3, :3]).as_quat())

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quaternion_xyzw)

    @property
    def euler_xyz(self) -> np.ndarray:
        """(3,) float: extrinsic x-y-z Euler angles in radians, as the paper's theta."""
        return self.rotation.as_euler("xyz")

    def matrix(self) -> np.ndarray:
        """(4, 4) float homogeneous transform world_from_object."""
        out = np.eye(4)
        out[:3, :3] = self.rotation.as_matrix()
        out[:3, 3] = self.position
        return out

    def transform_points(self, points: np.ndarray) -> np.ndarray:
        """Map (n, 3) object-frame points to the world frame."""
        return np.asarray(points) @ self.rotation.as_matrix().T + self.position

    def translated(self, offset: Sequence[float]) -> Pose:
        return Pose(self.position + np.asarray(offset, dtype=float), self.quaternion_xyzw)

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": [float(v) for v in self.position],
            "quaternion_xyzw": [float(v) for v in self.quaternion_xyzw],
            "euler_xyz": [float(v) for v in self.euler_xyz],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Pose:
        if "position" not in data or "quaternion_xyzw" not in data:
            raise ParameterError("a pose needs 'position' and 'quaternion_xyzw'")
        return cls(data["position"], data["quaternion_xyzw"])
