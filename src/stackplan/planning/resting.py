"""Stable resting poses of an object on a plane.

A rock dropped on a table comes to rest on one face of its convex hull whose polygon contains
the projection of the centre of mass. :func:`stable_faces` enumerates those faces with their
quasi-static probabilities (the solid angle of directions that roll into each face), the model
of trimesh's :func:`trimesh.poses.compute_stable_poses` vectorised (trimesh's loop over the
topple graph takes most of a second on a rock's 1000-face hull; this takes milliseconds, and
the tests compare the two). Candidate orientations drawn from these poses put a flat face
down, which random Euler angles (the paper's ``sample_pose``) almost never do.

Frames: a resting pose's ``rotation`` maps object-frame vectors to a *rest frame* whose z axis is
up, with the centre of mass at x = y = 0 and the base on the plane z = -``com_height_m``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.errors import GeometryError


@dataclass(frozen=True)
class RestingParams:
    """How resting poses are enumerated.

    Attributes
    ----------
    max_poses : int
        Keep at most this many poses per object (most probable first).
    min_probability : float
        Drop poses less probable than this (the list always keeps the most probable one).
    """

    max_poses: int = field(default=6, metadata={"help": "resting poses kept per object"})
    min_probability: float = field(
        default=0.01, metadata={"help": "drop resting poses less probable than this"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("max_poses",), minimum=1)
        paramcheck.numbers(self, ("min_probability",), maximum=1.0, strict_maximum=True)
        paramcheck.typed(self)


@dataclass(frozen=True)
class RestingPose:
    """One stable way for an object to lie on a plane.

    Attributes
    ----------
    index : int
        Rank among the object's poses (0 is the most probable).
    rotation_xyzw : (4,) float
        Rotation from the object frame to the rest frame (z up).
    probability : float
        Quasi-static probability of landing in this pose when dropped at random.
    com_height_m : float
        Height of the centre of mass above the plane.
    """

    index: int
    rotation_xyzw: np.ndarray
    probability: float
    com_height_m: float

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.rotation_xyzw)


def resting_poses(
    mesh: trimesh.Trimesh, *, params: RestingParams | None = None, name: str = "object"
) -> tuple[RestingPose, ...]:
    """Stable resting poses of ``mesh`` (object frame, centre of mass at the origin).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The full surface mesh in the object frame.
    params : RestingParams, optional
    name : str
        Used in error messages.

    Returns
    -------
    poses : tuple of RestingPose
        Most probable first; at least one.
    """
    params = params or RestingParams()
    vertices = np.asarray(mesh.vertices, dtype=float)
    if len(vertices) < 4 or not np.all(np.isfinite(vertices)):
        raise GeometryError(f"{name}: the mesh needs at least 4 finite vertices")
    try:
        hull = mesh.convex_hull
    except Exception as exc:  # qhull fails on flat or degenerate input
        raise GeometryError(f"{name}: no convex hull ({exc})") from None
    rotations, probabilities = stable_faces(hull)
    order = np.argsort(-np.asarray(probabilities), kind="stable")
    poses: list[RestingPose] = []
    hull_vertices = np.asarray(hull.vertices, dtype=float)
    for rank in order:
        probability = float(probabilities[rank])
        if poses and (probability < params.min_probability or len(poses) >= params.max_poses):
            break
        rotation = rotations[rank]
        low = float(rotation.apply(hull_vertices)[:, 2].min())
        poses.append(RestingPose(len(poses), rotation.as_quat(), probability, -low))
    return tuple(poses)


def _solid_angles(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(n,) solid angles of triangles (a, b, c) (each (n, 3)) seen from the origin
    (Van Oosterom and Strackee)."""
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    return np.abs(2.0 * np.arctan2(numerator, denominator))


def stable_faces(hull: trimesh.Trimesh) -> tuple[list[Rotation], np.ndarray]:
    """Quasi-static resting poses of a convex hull with its centre of mass at the origin.

    The same model as :func:`trimesh.poses.compute_stable_poses`, vectorised: a face is
    stable when the centre of mass projects inside it; a dropped object first lands on the
    face its direction from the centre of mass points through (so each face catches its solid
    angle), and an unstable face rolls over the edge its projected centre of mass lies beyond,
    onto the neighbouring face, until a stable face is reached. Neighbouring stable faces
    within 2 degrees are one pose.

    Returns
    -------
    rotations : list of Rotation
        Object frame to rest frame (the face down, z up), one per pose.
    probabilities : (k,) float
        Share of drop directions that end in each pose (sums to 1).
    """
    vertices = np.asarray(hull.vertices, dtype=float)
    faces = np.asarray(hull.faces)
    normals = np.asarray(hull.face_normals, dtype=float)
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    # projection of the centre of mass (origin) on each face plane, barycentric coordinates
    projection = np.einsum("ij,ij->i", normals, a)[:, None] * normals
    v0, v1, v2 = b - a, c - a, projection - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    denominator = np.where(np.abs(d00 * d11 - d01**2) > 1e-30, d00 * d11 - d01**2, 1e-30)
    w1 = (d11 * d20 - d01 * d21) / denominator
    w2 = (d00 * d21 - d01 * d20) / denominator
    weights = np.column_stack([1.0 - w1 - w2, w1, w2])  # of vertices 0, 1, 2
    stable = np.all(weights >= -1e-9, axis=1)
    # unstable faces roll over the edge opposite their most negative weight
    edge_to_faces: dict[tuple[int, int], list[int]] = {}
    for face, (i, j, k) in enumerate(faces):
        for edge in ((j, k), (k, i), (i, j)):
            edge_to_faces.setdefault((min(edge), max(edge)), []).append(face)
    worst = np.argmin(weights, axis=1)
    target = np.arange(len(faces))
    for face in np.flatnonzero(~stable):
        i, j, k = faces[face]
        edge = ((j, k), (k, i), (i, j))[worst[face]]
        neighbours = edge_to_faces.get((min(edge), max(edge)), [])
        target[face] = next((f for f in neighbours if f != face), face)
    # follow the rolls to a stable face (or to the lowest face of a cycle: numerical ties)
    height = np.einsum("ij,ij->i", normals, a)  # centre-of-mass height on each face
    sink = target.copy()
    for _ in range(len(faces)):
        following = sink[sink]
        if np.array_equal(following, sink):
            break
        sink = following
    for face in np.flatnonzero(~stable[sink]):
        seen = [int(face)]
        while sink[seen[-1]] not in seen and len(seen) < len(faces):
            seen.append(int(target[seen[-1]]))
        sink[face] = min(seen, key=lambda f: height[f])
    share = _solid_angles(a, b, c)
    share = share / share.sum()
    mass: dict[int, float] = {}
    for face, end in enumerate(sink):
        mass[int(end)] = mass.get(int(end), 0.0) + float(share[face])
    # merge nearly coplanar resting faces into one pose (the most probable speaks for it)
    poses: list[tuple[int, float]] = []
    for face, probability in sorted(mass.items(), key=lambda item: -item[1]):
        for index, (kept, total) in enumerate(poses):
            if float(normals[face] @ normals[kept]) > np.cos(np.radians(2.0)):
                poses[index] = (kept, total + probability)
                break
        else:
            poses.append((face, probability))
    rotations = [Rotation.align_vectors([[0.0, 0.0, -1.0]], [normals[f]])[0] for f, _ in poses]
    return rotations, np.array([p for _, p in poses])
