"""Stable resting poses of an object on a plane, and the surface it offers on top.

A rock dropped on a table comes to rest on one face of its convex hull whose polygon contains
the projection of the centre of mass. :func:`stable_faces` enumerates those faces with their
quasi-static probabilities (the solid angle of directions that roll into each face), the model
of trimesh's :func:`trimesh.poses.compute_stable_poses` vectorised (trimesh's loop over the
topple graph takes most of a second on a rock's 1000-face hull; this takes milliseconds, and
the tests compare the two). Candidate orientations drawn from these poses put a flat face
down, which random Euler angles (the paper's ``sample_pose``) almost never do.

For each resting pose this module also measures, from the geometry alone:

- the *base*: the polygon of hull vertices touching the plane, and the margin of the centre of
  mass inside it (how far it can be pushed before it tips);
- the *top*: the flattest, widest patch of the upper surface, where the next object would rest;
- from both, over the object's most probable poses, its :func:`flatness`: whether it can lie on
  a flat face and offer one on top, as a slab does and a broken rock seldom does.

Frames: a resting pose's ``rotation`` maps object-frame vectors to a *rest frame* whose z axis is
up, with the centre of mass at x = y = 0 and the base on the plane z = -``com_height_m``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.errors import GeometryError
from stackplan.planning.polygons import (
    chebyshev_centre,
    convex_hull_2d,
    polygon_area,
    signed_margin,
)

_BUNDLE_RAD = np.radians(3.0)  # upward hull faces closer than this propose one top plane
_MAX_PLANES = 24  # at most this many top planes are evaluated per pose


@dataclass(frozen=True)
class RestingParams:
    """How resting poses are enumerated and described.

    Attributes
    ----------
    max_poses : int
        Keep at most this many poses per object (most probable first).
    min_probability : float
        Drop poses less probable than this (the list always keeps the most probable one).
    base_tolerance_m : float
        Hull vertices within this height of the plane belong to the base polygon.
    top_tolerance_m : float
        Surface points within this depth below a top plane belong to the top patch.
    top_max_tilt_deg : float
        Only planes tilted at most this much from horizontal count as a top.
    """

    max_poses: int = field(default=6, metadata={"help": "resting poses kept per object"})
    min_probability: float = field(
        default=0.01, metadata={"help": "drop resting poses less probable than this"}
    )
    base_tolerance_m: float = field(
        default=0.0015, metadata={"help": "height band of the base polygon"}
    )
    top_tolerance_m: float = field(default=0.0025, metadata={"help": "depth band of the top patch"})
    top_max_tilt_deg: float = field(
        default=15.0, metadata={"help": "steepest plane that counts as a top"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("max_poses",), minimum=1)
        paramcheck.numbers(self, ("min_probability",), maximum=1.0, strict_maximum=True)
        paramcheck.numbers(self, ("base_tolerance_m", "top_tolerance_m"), strict=True)
        paramcheck.numbers(
            self, ("top_max_tilt_deg",), maximum=90.0, strict=True, strict_maximum=True
        )
        paramcheck.typed(self)


@dataclass(frozen=True)
class SurfacePatch:
    """A nearly planar patch of an object's surface (its base or its top).

    Attributes
    ----------
    polygon_xy : (k, 2) float
        Convex polygon of the patch projected on the horizontal plane, counter-clockwise.
    normal : (3,) float
        Outward unit normal of the patch's plane (up for a top, down for a base).
    height_m : float
        Height of the plane where it passes over the polygon's centroid.
    area_m2 : float
        Area of ``polygon_xy``.
    tilt_rad : float
        Angle between the plane and the horizontal.
    """

    polygon_xy: np.ndarray
    normal: np.ndarray
    height_m: float
    area_m2: float
    tilt_rad: float

    @property
    def centroid_xy(self) -> np.ndarray:
        """(2,) float: mean of the polygon's corners."""
        return self.polygon_xy.mean(axis=0)

    @property
    def inner_radius_m(self) -> float:
        """Radius of the largest circle inside ``polygon_xy`` (0 for a point or a segment)."""
        return chebyshev_centre(self.polygon_xy)[1]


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
    height_m : float
        Total height of the object in this pose.
    base : SurfacePatch
        Polygon of hull vertices on the plane, in rest-frame x, y (centre of mass at the origin).
    base_margin_m : float
        Distance from the centre of mass's projection to the edge of ``base`` (positive inside).
    top : SurfacePatch
        Best top patch, heights in the rest frame (centre of mass at height 0).
    """

    index: int
    rotation_xyzw: np.ndarray
    probability: float
    com_height_m: float
    height_m: float
    base: SurfacePatch
    base_margin_m: float
    top: SurfacePatch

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
        poses.append(_describe(len(poses), rotation, probability, hull_vertices, vertices, params))
    return tuple(poses)


def flatness(poses: Sequence[RestingPose], volume_m3: float, *, considered: int = 3) -> float:
    """How well an object lies flat and offers a flat top, scale-free.

    Over its ``considered`` most probable resting ``poses``: the largest
    ``min(r_base, r_top) / volume_m3 ** (1 / 3)``, where ``r_base`` and ``r_top`` are the
    radii of the largest circles inside the pose's base polygon and inside its top patch. A
    slab of the benchmark's (two nearly parallel bedding planes) scores 0.36 to 0.64; of its
    rocks with fracture faces, three in four score 0.06 to 0.28 (``docs/planners.md``).
    """
    if volume_m3 <= 0:
        raise GeometryError(f"flatness needs a positive volume, got {volume_m3!r}")
    best = 0.0
    for pose in poses[:considered]:
        best = max(best, min(pose.base.inner_radius_m, pose.top.inner_radius_m))
    return best / volume_m3 ** (1.0 / 3.0)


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


def free_poses(
    mesh: trimesh.Trimesh,
    count: int,
    *,
    rng: np.random.Generator,
    params: RestingParams | None = None,
    name: str = "object",
) -> tuple[RestingPose, ...]:
    """``count`` orientations drawn uniformly over SO(3), described like resting poses.

    On a plane they would tip over (their probability is 0 and their base margin often
    negative), but on a bumpy tower a dent of the object can sit on a bump: the landing and tip
    tests judge them on the tower, not on the plane. Indices count down from -1.
    """
    params = params or RestingParams()
    vertices = np.asarray(mesh.vertices, dtype=float)
    if len(vertices) < 4 or not np.all(np.isfinite(vertices)):
        raise GeometryError(f"{name}: the mesh needs at least 4 finite vertices")
    hull_vertices = np.asarray(mesh.convex_hull.vertices, dtype=float)
    rotations = Rotation.random(count, random_state=rng) if count else []
    return tuple(
        _describe(-1 - k, rotation, 0.0, hull_vertices, vertices, params)
        for k, rotation in enumerate(rotations)
    )


def _describe(
    index: int,
    rotation: Rotation,
    probability: float,
    hull_vertices: np.ndarray,
    vertices: np.ndarray,
    params: RestingParams,
) -> RestingPose:
    rested_hull = rotation.apply(hull_vertices)
    low = float(rested_hull[:, 2].min())
    high = float(rotation.apply(vertices)[:, 2].max())
    on_plane = rested_hull[rested_hull[:, 2] <= low + params.base_tolerance_m]
    base_polygon = convex_hull_2d(on_plane[:, :2])
    base = SurfacePatch(
        polygon_xy=base_polygon,
        normal=np.array([0.0, 0.0, -1.0]),
        height_m=low,
        area_m2=polygon_area(base_polygon),
        tilt_rad=0.0,
    )
    top = top_patch(
        rested_hull,
        tolerance_m=params.top_tolerance_m,
        max_tilt_rad=np.radians(params.top_max_tilt_deg),
    )
    return RestingPose(
        index=index,
        rotation_xyzw=rotation.as_quat(),
        probability=probability,
        com_height_m=-low,
        height_m=high - low,
        base=base,
        base_margin_m=signed_margin(np.zeros(2), base_polygon),
        top=top,
    )


def top_patch(
    points: np.ndarray, *, tolerance_m: float = 0.0025, max_tilt_rad: float = np.radians(25.0)
) -> SurfacePatch:
    """The flattest, widest upward patch of a point set's convex hull.

    Every upward hull face tilted at most ``max_tilt_rad`` proposes a plane (of a bundle of
    faces with normals within 3 degrees, the largest speaks for all; at most 24 planes); the
    points within ``tolerance_m`` below that plane form its patch. The patch whose area times
    ``1 - tilt / max_tilt_rad`` is largest wins: a wide, level top is what the next object needs.
    When no face is level enough the topmost point is returned as a degenerate patch (area 0,
    tilt ``pi / 2``), so a pointed top scores as badly as it is.

    Parameters
    ----------
    points : (n, 3) float
        Surface points (or hull vertices) in a frame whose z axis is up.
    tolerance_m : float
    max_tilt_rad : float

    Returns
    -------
    SurfacePatch
    """
    points = np.asarray(points, dtype=float)
    hull = trimesh.convex.convex_hull(points)
    hull_vertices = np.asarray(hull.vertices)
    normals = np.asarray(hull.face_normals)
    faces = np.asarray(hull.faces)
    cos_limit = np.cos(max_tilt_rad)
    best: tuple[float, SurfacePatch] | None = None
    upward = np.flatnonzero(normals[:, 2] >= cos_limit)
    # a curved top has many nearly parallel faces proposing nearly the same patch: keep the
    # largest face of each bundle of normals within ``_BUNDLE_RAD`` (largest area first)
    areas = np.asarray(hull.area_faces)[upward]
    chosen: list[int] = []
    for face in upward[np.argsort(-areas, kind="stable")]:
        if len(chosen) >= _MAX_PLANES:
            break
        if any(float(normals[face] @ normals[other]) > np.cos(_BUNDLE_RAD) for other in chosen):
            continue
        chosen.append(int(face))
    for face in chosen:
        normal = normals[face]
        offset = float(normal @ hull_vertices[faces[face][0]])
        depth = offset - hull_vertices @ normal
        patch_points = hull_vertices[depth <= tolerance_m]
        polygon = convex_hull_2d(patch_points[:, :2])
        area = polygon_area(polygon)
        tilt = float(np.arccos(np.clip(normal[2], -1.0, 1.0)))
        score = area * (1.0 - tilt / max_tilt_rad)
        if best is None or score > best[0]:
            centre = polygon.mean(axis=0)
            height = (offset - normal[0] * centre[0] - normal[1] * centre[1]) / normal[2]
            best = (
                score,
                SurfacePatch(
                    polygon_xy=polygon,
                    normal=normal.copy(),
                    height_m=float(height),
                    area_m2=area,
                    tilt_rad=tilt,
                ),
            )
    if best is not None:
        return best[1]
    apex = hull_vertices[int(np.argmax(hull_vertices[:, 2]))]
    return SurfacePatch(
        polygon_xy=apex[None, :2].copy(),
        normal=np.array([0.0, 0.0, 1.0]),
        height_m=float(apex[2]),
        area_m2=0.0,
        tilt_rad=float(np.pi / 2),
    )
