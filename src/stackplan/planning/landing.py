"""Where a candidate lands on the tower and what holds it there, from geometry alone.

Before anything is simulated, a candidate orientation and position can be judged by lowering
the object onto the tower: the top of the tower is a height map (from the objects' convex
collision parts, so it is what physics collides with), the underside of the candidate a cloud
of surface points. Lowered straight down, the candidate first touches where its gap to the
tower is smallest; the points within a small band of that touch are where it will come to
rest, and their convex hull is its predicted polygon of support. A candidate whose centre of
mass sits well inside that polygon lands on several points at once and stays (it does not
have to rock to find its rest); one whose polygon is a point or misses the centre of mass will
roll. This ranks thousands of (orientation, offset) pairs in the time one release takes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.planning.convexparts import ConvexParts
from stackplan.planning.polygons import convex_hull_2d, signed_margin


@dataclass(frozen=True)
class HeightMap:
    """The top of the tower on a regular grid; the ground (height 0) elsewhere.

    Attributes
    ----------
    origin_xy : (2,) float
        Position of cell (0, 0).
    spacing_m : float
    heights : (nx, ny) float
        Highest point of the tower over each grid point (0 where only the ground is).
    tower : (nx, ny) bool
        Whether a tower object (not the ground) is under the grid point.
    """

    origin_xy: np.ndarray
    spacing_m: float
    heights: np.ndarray
    tower: np.ndarray

    @classmethod
    def ground(cls) -> HeightMap:
        """The empty tower: the ground plane."""
        return cls(np.zeros(2), 1.0, np.zeros((2, 2)), np.zeros((2, 2), dtype=bool))

    def sample(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights (bilinear) and tower flags (nearest) at ``xy`` (..., 2).

        Outside the grid the ground is at height 0.
        """
        xy = np.asarray(xy, dtype=float)
        uv = (xy - self.origin_xy) / self.spacing_m
        nx, ny = self.heights.shape
        i0 = np.floor(uv[..., 0]).astype(int)
        j0 = np.floor(uv[..., 1]).astype(int)
        inside = (i0 >= 0) & (j0 >= 0) & (i0 < nx - 1) & (j0 < ny - 1)
        i = np.clip(i0, 0, nx - 2)
        j = np.clip(j0, 0, ny - 2)
        fu = np.clip(uv[..., 0] - i, 0.0, 1.0)
        fv = np.clip(uv[..., 1] - j, 0.0, 1.0)
        h = self.heights
        value = (
            h[i, j] * (1 - fu) * (1 - fv)
            + h[i + 1, j] * fu * (1 - fv)
            + h[i, j + 1] * (1 - fu) * fv
            + h[i + 1, j + 1] * fu * fv
        )
        nearest = self.tower[
            np.clip(np.rint(uv[..., 0]).astype(int), 0, nx - 1),
            np.clip(np.rint(uv[..., 1]).astype(int), 0, ny - 1),
        ]
        return np.where(inside, value, 0.0), inside & nearest


@dataclass(frozen=True)
class LayeredHeightMap:
    """The top of several objects' height maps: the highest of them at every point."""

    layers: tuple[HeightMap, ...]

    def sample(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights and tower flags at ``xy`` (..., 2) (the ground, 0, where no layer is)."""
        xy = np.asarray(xy, dtype=float)
        height = np.zeros(xy.shape[:-1])
        tower = np.zeros(xy.shape[:-1], dtype=bool)
        for layer in self.layers:
            h, t = layer.sample(xy)
            height = np.maximum(height, np.where(t, h, 0.0))
            tower |= t
        return height, tower


HeightField = HeightMap | LayeredHeightMap


def tower_heightmap(parts: Sequence[ConvexParts], *, spacing_m: float = 0.003) -> HeightMap:
    """Height map of the top of the placed ``parts`` (world frame), on a grid over them."""
    if not parts:
        return HeightMap.ground()
    low = np.min([p.bounds[0, :2] for p in parts], axis=0) - spacing_m
    high = np.max([p.bounds[1, :2] for p in parts], axis=0) + spacing_m
    counts = np.ceil((high - low) / spacing_m).astype(int) + 1
    gx, gy = np.meshgrid(
        low[0] + spacing_m * np.arange(counts[0]),
        low[1] + spacing_m * np.arange(counts[1]),
        indexing="ij",
    )
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    top = np.full(len(xy), -np.inf)
    for body in parts:
        top = np.maximum(top, body.vertical_extent(xy)[1])
    tower = np.isfinite(top) & (top > 0.0)
    heights = np.where(tower, top, 0.0).reshape(counts)
    return HeightMap(low, spacing_m, heights, tower.reshape(counts))


def surface_points(
    mesh: trimesh.Trimesh, *, spacing_m: float = 0.003, max_count: int = 20000
) -> np.ndarray:
    """(n, 3) points covering a mesh's surface about ``spacing_m`` apart: its vertices and
    area-weighted samples (fixed seed, so the same mesh gives the same points).

    Dense enough that lowering the object onto a curved top errs by a few hundredths of a
    millimetre (the height a curve of radius R drops over half a spacing is
    ``(spacing / 2)^2 / 2R``), which :func:`tip_margin` divides by ``sin(tip)``.
    """
    count = int(min(max_count, max(500, np.ceil(mesh.area / spacing_m**2))))
    samples, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
    return np.vstack([np.asarray(mesh.vertices, dtype=float), np.asarray(samples, dtype=float)])


@dataclass(frozen=True)
class Landing:
    """A candidate lowered onto the tower.

    Attributes
    ----------
    com_height_m : float
        Height of its centre of mass when it first touches.
    support_xy : (k, 2) float
        Predicted polygon of support: hull of the points within the band of touching.
    margin_m : float
        Margin of the centre of mass in ``support_xy`` (negative outside).
    on_ground : bool
        Some of those points rest on the ground instead of the tower.
    tilt_rad : float
        Slope of what it rests on: of the plane through the touching points of the tower,
        or of the height map's gradient where there are too few to fit one.
    """

    com_height_m: float
    support_xy: np.ndarray
    margin_m: float
    on_ground: bool
    tilt_rad: float = 0.0


def land(
    points: np.ndarray,
    offsets: np.ndarray,
    heightmap: HeightField,
    *,
    band_m: float,
) -> list[Landing]:
    """Lower a rotated point cloud onto ``heightmap`` at each horizontal offset.

    Parameters
    ----------
    points : (n, 3) float
        The candidate's surface points, rotated into the world's axes, centre of mass at the
        origin.
    offsets : (k, 2) float
        Where its centre of mass goes, horizontally.
    heightmap : HeightMap or LayeredHeightMap
    band_m : float
        Points this close to touching count as support.

    Returns
    -------
    list of Landing
        One per offset.
    """
    offsets = np.asarray(offsets, dtype=float).reshape(-1, 2)
    cloud = _underside(points)
    xy = cloud[None, :, :2] + offsets[:, None, :]  # (k, m, 2)
    floor, on_tower = heightmap.sample(xy)
    rise = floor - cloud[None, :, 2]  # the centre of mass height that makes each point touch
    com_height = rise.max(axis=1)
    gap = com_height[:, None] - rise
    out = []
    for k in range(len(offsets)):
        touching = gap[k] <= band_m
        polygon = convex_hull_2d(xy[k][touching], tolerance_m=1e-4)
        out.append(
            Landing(
                com_height_m=float(com_height[k]),
                support_xy=polygon,
                margin_m=signed_margin(offsets[k], polygon),
                on_ground=bool(np.any(touching & ~on_tower[k])),
                tilt_rad=_slope(xy[k][touching], floor[k][touching], heightmap),
            )
        )
    return out


def _slope(xy: np.ndarray, heights: np.ndarray, heightmap: HeightField) -> float:
    """Tilt of the surface under touching points ``xy`` (m, 2) with ``heights`` (m,): a plane
    fit when they span an area, else the height map's gradient at their centre."""
    if len(xy) >= 3 and convex_hull_2d(xy, tolerance_m=1e-4).shape[0] >= 3:
        design = np.column_stack([xy, np.ones(len(xy))])
        (a, b, _), *_ = np.linalg.lstsq(design, heights, rcond=None)
    else:
        centre = xy.mean(axis=0)
        step = 0.003
        probe = centre + np.array([[step, 0.0], [-step, 0.0], [0.0, step], [0.0, -step]])
        h, _ = heightmap.sample(probe)
        a, b = (h[0] - h[1]) / (2 * step), (h[2] - h[3]) / (2 * step)
    return float(np.arctan(np.hypot(a, b)))


def _lowered(
    points: np.ndarray, offset: np.ndarray, heightmap: HeightField
) -> tuple[float, np.ndarray]:
    """Lower ``points`` (n, 3) at ``offset`` (2,): the height of their frame's origin at first
    touch, and the touching point's position (3,) relative to that origin."""
    cloud = _underside(points)
    floor, _ = heightmap.sample(cloud[:, :2] + offset)
    rise = floor - cloud[:, 2]
    first = int(np.argmax(rise))
    return float(rise[first]), cloud[first]


def tip_margin(
    points: np.ndarray,
    offset: np.ndarray,
    heightmap: HeightField,
    *,
    tip_rad: float = np.radians(4.0),
    directions: int = 8,
    band_m: float = 0.002,
    com: np.ndarray | None = None,
) -> float:
    """How far the landed candidate is from rolling off: its effective margin against tipping.

    The landed candidate is tipped by ``tip_rad`` in ``directions`` horizontal directions,
    about an axis through the centre of its contact region (a rock pivots on what it stands
    on, and a rolling contact moves with it), then lowered again until it touches. At a stable
    rest every tip lifts the centre of mass; the smallest lift divided by ``sin(tip_rad)`` is
    the margin. On a flat contact it is the distance from the centre of mass to the edge of
    support in the weakest direction (less a second-order term in the height of the centre of
    mass); on curved ones it also counts rolling, which a polygon of contact points cannot see:
    a tall stone on a dome, or a ball on a ball, comes out negative.

    Parameters
    ----------
    points : (n, 3) float
        Surface points of the body that touches, rotated into the world's axes, relative to
        its frame's origin (its centre of mass).
    offset : (2,) float
        Where that origin is, horizontally.
    heightmap : HeightMap or LayeredHeightMap
        What it stands on.
    tip_rad : float
    directions : int
    band_m : float
        Points this close to touching form the contact region.
    com : (3,) float, optional
        The centre of mass of what tips, relative to the origin (default: the origin). For a
        sub-stack, the combined centre of mass of the body and everything it carries.

    Returns
    -------
    float
        Metres.
    """
    offset = np.asarray(offset, dtype=float)
    com = np.zeros(3) if com is None else np.asarray(com, dtype=float)
    height, _ = _lowered(points, offset, heightmap)
    cloud = _underside(points)
    floor, _ = heightmap.sample(cloud[:, :2] + offset)
    touching = cloud[(height + cloud[:, 2]) - floor <= band_m]
    pivot = touching.mean(axis=0)  # centre of the contact region, relative to the origin
    angles = 2.0 * np.pi * np.arange(directions) / directions
    axes = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(directions)])
    lifts = []
    for axis in axes:
        turn = Rotation.from_rotvec(axis * tip_rad)
        moved = turn.apply(points - pivot) + pivot  # tipped about the pivot
        centre = turn.apply(com - pivot) + pivot  # where the centre of mass went
        origin, _ = _lowered(moved, offset, heightmap)
        lifts.append(origin + centre[2] - (height + com[2]))
    return float(min(lifts) / np.sin(tip_rad))


def _underside(points: np.ndarray, depth_m: float = 0.02) -> np.ndarray:
    """The points within ``depth_m`` of the lowest: all that can touch what is below."""
    return points[points[:, 2] <= points[:, 2].min() + depth_m]


def substack_tip_margins(
    points: Sequence[np.ndarray],
    poses_xyz: np.ndarray,
    masses_kg: np.ndarray,
    supports: Sequence[HeightField],
    *,
    tip_rad: float = np.radians(4.0),
    band_m: float = 0.002,
    load_kg: float = 0.0,
    load_xyz: np.ndarray | None = None,
) -> np.ndarray:
    """Tip margin of everything above each interface of a tower, as one rigid body.

    Parameters
    ----------
    points : sequence of (p_i, 3) float
        Surface points of each object, bottom first, rotated into the world's axes, relative
        to its centre of mass.
    poses_xyz : (n, 3) float
        Centre of mass of each object.
    masses_kg : (n,) float
    supports : sequence of HeightField
        ``supports[i]``: what object ``i`` stands on (the objects below it, or the ground).
    load_kg, load_xyz : float, (3,) float
        A load carried on top of the tower (a stone still to come), counted in every
        interface's centre of mass.

    Returns
    -------
    (n,) float
        ``[i]``: margin of objects ``i .. n-1`` tipping together on object ``i``'s contact.
    """
    poses_xyz = np.asarray(poses_xyz, dtype=float).reshape(-1, 3)
    masses = np.asarray(masses_kg, dtype=float)
    weight = np.cumsum(masses[::-1])[::-1]
    moment = np.cumsum((masses[:, None] * poses_xyz)[::-1], axis=0)[::-1]
    if load_kg > 0 and load_xyz is not None:
        weight = weight + load_kg
        moment = moment + load_kg * np.asarray(load_xyz, dtype=float)
    above = moment / weight[:, None]
    return np.array(
        [
            tip_margin(
                points[i],
                poses_xyz[i, :2],
                supports[i],
                tip_rad=tip_rad,
                band_m=band_m,
                com=above[i] - poses_xyz[i],
            )
            for i in range(len(masses))
        ]
    )
