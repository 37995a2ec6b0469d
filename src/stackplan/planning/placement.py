"""Candidate placements from geometry alone: where each stone comes to rest on the tower's top.

For every remaining object, every orientation (its most probable resting poses on a plane, each
at several yaws) is lowered onto the tower's actual top surface at many x-y
offsets at once (:func:`stackplan.geometry.heightmap.contact_heights`). At the offsets whose
first touch already has support around the centre of mass, the object is settled by a small
tilt about its centre of mass (:func:`stackplan.planning.statics.rest`) and screened by
statics: the centre of mass must lie inside the new contact polygon, the contact forces inside
the friction cones, and the centre of mass of everything above each interface below inside
that interface's contacts, all with a margin. What passes is ranked by that margin and by the
margin the centre of the flat top it leaves would give the stones to come; the best of those
are ranked again by their rocking barrier (:func:`rocking_ranked`): how far a centre of mass
must rise for a stone to tilt over by a few degrees, which a placement error does.

No physics runs here: thousands of candidates a layer cost about what a few physics drops do.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.assets.objectdef import (
    ObjectDef,
    fine_part_meshes,
    load_object,
    stored_surface_points,
)
from stackplan.geometry import heightmap
from stackplan.geometry.heightmap import HeightMap
from stackplan.physics.pose import Pose
from stackplan.planning.polygons import (
    convex_hull_2d,
    next_corners,
    polygon_area,
    signed_margin,
)
from stackplan.planning.resting import RestingParams, resting_poses
from stackplan.planning.statics import friction_feasible, rest

#: Cell size of every height map, metres. A stone's surface points are half a cell apart
#: (:data:`stackplan.geometry.heightmap.SURFACE_SPACING_M`, at which preprocessing stores them).
CELL_M = 0.003
#: pybullet's convex parts come to rest a little apart: two stones' parts about 1.6 mm, a
#: stone's about 1 mm above the ground (measured with the default ``collision_margin_m`` of
#: 0). Every stone's surface counts this much proud of its parts.
PROUD_M = 0.0008
#: Underside cells within this of a first touch count towards the support of an offset.
TOUCH_BAND_M = 0.003
#: Cells this close to the terrain at rest are contacts (the compliance of stone on stone).
CONTACT_TOL_M = 0.001
#: The largest tilt a stone may make about its first contacts to come to rest.
MAX_TILT_RAD = np.radians(15.0)
#: A rest that tilts a stone by more than this is settled a second time from the tilted pose.
EXACT_TILT_RAD = np.radians(2.0)
#: Top cells this far below the highest point of a stone still belong to its flat top.
TOP_BAND_M = 0.004
#: Released this far above its computed rest, so the stone is never released inside the tower.
LIFT_M = 0.0005
#: The smallest statics margin a candidate may have: a placement error of a few millimetres
#: must not carry a centre of mass past the edge of its support.
MIN_MARGIN_M = 0.005
#: Offsets of the centre of mass are tried on a lattice of this many cells.
OFFSET_STEP = 2
#: Share of the weight that friction must carry with margin: the cone's coefficient is the
#: contact's (the product of the two objects') times this.
FRICTION_SAFETY = 0.8
#: The rocking barrier (:func:`rocking_rise`) tilts a stone this far, in this many directions:
#: a little less than the judge's ``rotation_deg`` (10), past which a stone has tipped.
ROCK_TILT_RAD = np.radians(9.0)
ROCK_DIRECTIONS = 8
#: The points of a stone's underside the rocking barrier lowers: those this close to its
#: lowest, at most ``BOTTOM_POINTS`` of them (a height map's cell holds several).
BOTTOM_BAND_M = 0.03
BOTTOM_POINTS = 3000
#: The finalists are the first ``RANKED_PER_FINALIST`` times ``finalists`` candidates by statics
#: margin, ranked again by their rocking barrier.
RANKED_PER_FINALIST = 3


@dataclass(frozen=True)
class Orientation:
    """One way to hold an object: its rotation and underside, precomputed once per plan."""

    rotation: Rotation  # object frame -> world, before the rest's tilt
    under: HeightMap  # underside relative to the centre of mass


@dataclass(frozen=True)
class Shape:
    """An object's geometry as the candidate search needs it."""

    obj: ObjectDef
    points: np.ndarray  # (n, 3) surface points, object frame
    coarse: np.ndarray  # (m, 3) sparser surface points, for the top a placement leaves
    orientations: tuple[Orientation, ...]


@dataclass(frozen=True)
class Interface:
    """Where a placed stone touches what is below it, and what it carries."""

    contacts: np.ndarray  # (n, 3) world
    normals: np.ndarray  # (n, 3) into the stone above
    friction: float  # of the two stones' contact
    mass_above_kg: float  # this stone and everything on it
    moment_above: np.ndarray  # (3,) mass-weighted centre of mass of what is above

    @property
    def contacts_xy(self) -> np.ndarray:
        return self.contacts[:, :2]

    @functools.cached_property
    def polygon(self) -> np.ndarray:
        """Counter-clockwise convex hull of the contacts, x, y."""
        return convex_hull_2d(self.contacts_xy) if len(self.contacts) else np.zeros((0, 2))

    def carried_com(self, mass_kg: float, com: np.ndarray) -> np.ndarray:
        """The centre of mass of what this interface carries once an object of ``mass_kg``
        rests on the tower with its centre of mass at ``com`` ((..., 2) x, y or (..., 3))."""
        com = np.asarray(com)
        return (self.moment_above[: com.shape[-1]] + mass_kg * com) / (self.mass_above_kg + mass_kg)


@dataclass(frozen=True)
class Tower:
    """The geometric state of a tower the search places on (its objects as they rest)."""

    terrain: HeightMap | None  # top surface; None for the bare ground
    top_region: np.ndarray  # (k, 2) world x, y where the next centre of mass may go
    interfaces: tuple[Interface, ...]
    friction: float  # the top object's friction coefficient
    # per stone: the terrain it rests on (None: the ground) and its underside points (world)
    levels: tuple[HeightMap | None, ...] = ()
    bottoms: tuple[np.ndarray, ...] = ()

    @functools.cached_property
    def lattice(self) -> np.ndarray:
        """(k, 2) world x, y on a lattice of ``OFFSET_STEP`` cells inside the top region: where
        the candidates' centres of mass are tried (the region's centre when none is inside)."""
        region = self.top_region
        lo, hi = region.min(axis=0), region.max(axis=0)
        step = OFFSET_STEP * CELL_M
        xs = np.arange(lo[0], hi[0] + 1e-9, step)
        ys = np.arange(lo[1], hi[1] + 1e-9, step)
        grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        if len(region) >= 3:
            grid = grid[_line_margins(grid, region) >= 0]
        if len(grid) == 0:
            grid = region.mean(axis=0, keepdims=True)
        return grid


@dataclass(frozen=True)
class Candidate:
    """A screened placement: the pose to release at and its scores."""

    obj: ObjectDef
    pose: Pose
    score: float
    margin_m: float  # the smallest statics margin, this stone's and every interface's below
    support_area_m2: float
    grip: tuple[np.ndarray, np.ndarray, float] | None = None  # contact points, normals, friction
    loads: tuple[tuple[Interface, np.ndarray], ...] = ()  # interfaces above the base, new centre
    extra: dict = field(default_factory=dict)


def collision_parts(obj: ObjectDef) -> list[trimesh.Trimesh]:
    """The convex parts of ``obj``'s precise (``full``) definition, object frame (the full mesh
    when ``object.json`` lists none)."""
    return fine_part_meshes(obj.folder, obj.metadata.get("files", {}))


@functools.lru_cache(maxsize=64)
def _surface_points(folder: str, sha256: str) -> np.ndarray:
    """The surface points of the object in ``folder`` (copy before use), once per process and
    object version (``sha256`` of its ``object.json``): closed-loop execution plans on the
    same objects after every placement. Read from the file preprocessing stored them in
    (``files.surface_points``); computed from the fine parts when ``object.json`` lists none
    at :data:`~stackplan.geometry.heightmap.SURFACE_SPACING_M` (an older objects set)."""
    obj = load_object(folder)
    stored = stored_surface_points(obj, heightmap.SURFACE_SPACING_M)
    if stored is not None:
        return stored
    return heightmap.union_surface_points(
        collision_parts(obj), spacing_m=heightmap.SURFACE_SPACING_M
    )


def shape_of(
    obj: ObjectDef,
    *,
    resting: int,
    yaws: int,
    rng: np.random.Generator,
) -> Shape:
    """Surface points and the orientations to try of ``obj``: its ``resting`` most probable
    resting poses on a plane, each at ``yaws`` yaws evenly spaced from a random phase (drawn
    with ``rng``)."""
    mesh: trimesh.Trimesh = obj.load_mesh()
    # heights from the convex parts that physics collides (its precise definition), not from
    # the scan: the parts bridge the scan's small hollows, by a millimetre or more
    points = _surface_points(str(obj.folder), obj.sha256).copy()
    orientations = []
    for pose in resting_poses(mesh, params=RestingParams(max_poses=resting), name=obj.id):
        phase = rng.uniform(0.0, 2 * np.pi)
        for k in range(yaws):
            yaw = Rotation.from_euler("z", phase + 2 * np.pi * k / yaws)
            rotation = yaw * pose.rotation
            under = heightmap.underside(rotation.apply(points), cell_m=CELL_M)
            under = HeightMap(under.origin_xy, under.cell_m, under.z - PROUD_M)
            orientations.append(Orientation(rotation, under))
    coarse = points[:: max(1, len(points) // 20000)]
    return Shape(obj, points, coarse, tuple(orientations))


def tower_of(
    objects: Sequence[ObjectDef],
    shapes: dict[str, Shape],
    poses: Sequence[Pose],
    contacts: Sequence[tuple[np.ndarray, np.ndarray, float]],
) -> Tower:
    """The geometric tower of ``objects`` resting at ``poses``; ``contacts[k]`` are the points
    (n, 3) where object ``k`` touches what is below it (the ground for the first), their
    normals (n, 3, into object ``k``) and the contact's friction coefficient."""
    if not objects:
        return Tower(None, np.zeros((1, 2)), (), 1.0)
    clouds = [
        pose.transform_points(shapes[o.id].points) for o, pose in zip(objects, poses, strict=True)
    ]
    every = np.vstack(clouds)
    reach = max(float(np.linalg.norm(s.obj.extents_m)) for s in shapes.values())
    # column by column: numpy reduces a row-major (n, 2) slice many times slower
    x, y = every[:, 0], every[:, 1]
    lo = np.floor((np.array([x.min(), y.min()]) - reach) / CELL_M) * CELL_M
    hi = np.array([x.max(), y.max()]) + reach
    shape = tuple(int(v) for v in np.floor((hi - lo) / CELL_M) + 1)

    def terrain_of(clouds: Sequence[np.ndarray]) -> HeightMap:
        top = heightmap.rasterize(
            np.vstack(clouds), cell_m=CELL_M, upward=True, origin_xy=lo, shape=shape
        )
        return HeightMap(top.origin_xy, top.cell_m, top.z + PROUD_M)

    terrain = terrain_of(clouds)
    levels = (None, *(terrain_of(clouds[:k]) for k in range(1, len(clouds))))
    bottoms = tuple(
        _bottom(pose.transform_points(shapes[o.id].coarse))
        for o, pose in zip(objects, poses, strict=True)
    )
    top = clouds[-1]
    upper = top[top[:, 2] >= top[:, 2].max() - 0.02]
    region = convex_hull_2d(upper[:, :2])
    masses = np.array([o.mass_kg for o in objects])
    coms = np.array([p.position for p in poses])
    interfaces = []
    for k in range(len(objects)):
        points, normals, friction = contacts[k]
        interfaces.append(
            Interface(
                contacts=np.asarray(points).reshape(-1, 3),
                normals=np.asarray(normals).reshape(-1, 3),
                friction=float(friction),
                mass_above_kg=float(masses[k:].sum()),
                moment_above=(masses[k:, None] * coms[k:]).sum(axis=0),
            )
        )
    return Tower(terrain, region, tuple(interfaces), float(objects[-1].friction), levels, bottoms)


def _bottom(points: np.ndarray) -> np.ndarray:
    """The points (n, 3) within ``BOTTOM_BAND_M`` of the lowest (those that can touch below),
    at most ``BOTTOM_POINTS`` of them."""
    low = points[points[:, 2] <= points[:, 2].min() + BOTTOM_BAND_M]
    return low[:: max(1, len(low) // BOTTOM_POINTS)]


def _offsets(tower: Tower, under: HeightMap) -> np.ndarray:
    """Cell offsets that put the centre of mass on a lattice inside the tower's top region."""
    terrain = tower.terrain
    assert terrain is not None
    offsets = np.round((tower.lattice + under.origin_xy - terrain.origin_xy) / CELL_M)
    return _unique_rows(offsets.astype(np.int64))


def _unique_rows(cells: np.ndarray) -> np.ndarray:
    """The distinct rows of ``cells`` (n, 2) int, in the order of ``np.unique(cells, axis=0)``
    (by the first column, then the second), found as the distinct values of one whole-number
    key per row (a fraction of the time of ``np.unique``'s rows)."""
    low = cells.min(axis=0)
    span = cells[:, 1].max() - low[1] + 1
    keys = np.unique((cells[:, 0] - low[0]) * span + (cells[:, 1] - low[1]))
    return np.column_stack([keys // span + low[0], keys % span + low[1]])


def _line_margins(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(k,) distance of each of ``points`` (k, 2) inside the edge lines of a counter-clockwise
    convex ``polygon`` (the least over its edges; negative outside, -inf without area)."""
    if len(polygon) < 3:
        return np.full(len(points), -np.inf)
    edges = next_corners(polygon) - polygon
    lengths = np.linalg.norm(edges, axis=1)
    rel = points[:, None, :] - polygon[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    return (cross / np.maximum(lengths, 1e-12)[None]).min(axis=1)


def _interface_margins(tower: Tower, mass_kg: float, com_xy: np.ndarray) -> np.ndarray:
    """(k,) the least margin over the tower's interfaces of the centre of mass of what each
    carries once an object of ``mass_kg`` rests with its centre of mass at each of ``com_xy``."""
    least = np.full(len(com_xy), np.inf)
    for interface in tower.interfaces:
        above = interface.carried_com(mass_kg, com_xy)
        least = np.minimum(least, _line_margins(above, interface.polygon))
    return least


def _support_proxy(gap: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Per offset, the fewest touching cells in any quadrant around the centre of mass (a
    stone with touching cells on every side needs little tilt to rest). gap: (k, h, w), xy:
    (h * w, 2) the cells' x, y relative to the centre of mass."""
    touch = np.isfinite(gap) & (gap < TOUCH_BAND_M)
    right, up = xy[:, 0] >= 0, xy[:, 1] >= 0
    quadrants = np.column_stack([right & up, ~right & up, ~right & ~up, right & ~up])
    # touching cells per quadrant: whole numbers, exact in floating point
    counts = touch.reshape(len(gap), -1).astype(float) @ quadrants.astype(float)
    return counts.min(axis=1)


def _normals(terrain: HeightMap, cells: np.ndarray) -> np.ndarray:
    """(n, 3) upward unit normals of the terrain at terrain cells (n, 2)."""
    gx, gy = terrain.gradient
    i, j = cells[:, 0].clip(0, gx.shape[0] - 1), cells[:, 1].clip(0, gx.shape[1] - 1)
    n = np.column_stack([-gx[i, j], -gy[i, j], np.ones(len(cells))])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def flat_top(points: np.ndarray) -> np.ndarray:
    """Where the flat top of a stone is (its points in the world, (n, 3)): the centroid (2,) of
    the hull of the points within ``TOP_BAND_M`` of its highest, where the next stone rests."""
    flat = points[points[:, 2] >= points[:, 2].max() - TOP_BAND_M, :2]
    polygon = convex_hull_2d(flat) if len(flat) >= 3 else flat
    if len(polygon) < 3:
        return flat.mean(axis=0)
    return polygon.mean(axis=0)


def _screened(
    shape: Shape,
    orientation: Orientation,
    tower: Tower,
    offset: np.ndarray,
    com_z: float,
    *,
    friction: float,
) -> Candidate | None:
    """Settle one touch, screen it by statics and score it; None when it fails the screen.

    The rest's tilt is worked out for small angles; a stone that tilts by more than
    ``EXACT_TILT_RAD`` is turned by it exactly, lowered again at the same place and settled
    once more, so what is screened is where it really rests."""
    under = orientation.under
    rotation = orientation.rotation
    for attempt in range(2):
        xy = under.centre_grid
        if tower.terrain is None:
            gap = under.z.reshape(-1) - np.nanmin(under.z)
            com_xy = np.zeros(2)
            ground_cells = np.zeros(gap.shape, dtype=bool)
            com_z = -float(np.nanmin(under.z))
        else:
            terrain = tower.terrain
            gap = heightmap.gaps(terrain, under, offset, com_z).reshape(-1)
            below = com_z + under.z.reshape(-1) - gap  # the terrain under each cell
            ground_cells = below < 0.001
            com_xy = heightmap.com_xy_of(terrain, under, offset[None])[0]
        settled = rest(gap, xy, max_tilt_rad=MAX_TILT_RAD, contact_tol_m=CONTACT_TOL_M)
        if settled is None or len(settled.contacts) < 3:
            return None
        if attempt or tower.terrain is None or settled.rotation.magnitude() < EXACT_TILT_RAD:
            break
        rotation = settled.rotation * rotation
        under = heightmap.underside(rotation.apply(shape.points), cell_m=CELL_M)
        under = HeightMap(under.origin_xy, under.cell_m, under.z - PROUD_M)
        offset = heightmap.cell_offset(terrain, under, com_xy)
        com_z = float(heightmap.contact_heights(terrain, under, offset[None])[0])
    if tower.terrain is not None and np.any(ground_cells[settled.contacts]):
        return None  # it would lean on the ground beside the tower
    contact_xy = xy[settled.contacts]
    margins = [settled.margin_m]
    grip = None
    if tower.terrain is not None:
        cells = np.stack(np.unravel_index(settled.contacts, under.shape), axis=1) + offset[None]
        # contact points relative to the centre of mass: the underside cells' heights
        points = np.column_stack([contact_xy, under.z.reshape(-1)[settled.contacts]])
        grip = (points, _normals(tower.terrain, cells), friction * FRICTION_SAFETY)
    mass = shape.obj.mass_kg
    for interface in tower.interfaces:
        margins.append(signed_margin(interface.carried_com(mass, com_xy), interface.polygon))
    margin = float(min(margins))
    if margin < MIN_MARGIN_M:
        return None
    rotation = settled.rotation * rotation
    position = np.array([com_xy[0], com_xy[1], com_z + settled.drop_m + LIFT_M])
    pose = Pose.from_rotation(position, rotation)
    top_xy = flat_top(pose.transform_points(shape.coarse))
    # the stones still to come rest on that top: in the end what every interface carries has
    # its centre of mass over it, so its margin there is what the tower can still take
    polygons = [settled.polygon, *(i.polygon for i in tower.interfaces[1:])]
    future = min(signed_margin(top_xy, polygon) for polygon in polygons)
    area = polygon_area(settled.polygon)
    return Candidate(
        obj=shape.obj,
        pose=pose,
        score=min(margin, future),
        margin_m=margin,
        support_area_m2=area,
        grip=grip,
        loads=tuple(
            (interface, interface.carried_com(mass, pose.position))
            for interface in tower.interfaces[1:]
        ),
        extra={
            "own_margin_mm": settled.margin_m * 1000.0,
            "future_margin_mm": future * 1000.0,
            "contacts": len(settled.contacts),
            "tilt_deg": float(np.degrees(settled.rotation.magnitude())),
        },
    )


def holds_by_friction(candidate: Candidate) -> bool:
    """Can forces inside the friction cones carry the candidate at its contacts, and every
    stone below (but the base) with all it carries then, at its contacts? Checked only for the
    candidates that reach physics: a linear programme each."""
    if candidate.grip is not None:
        points, normals, friction = candidate.grip
        if not friction_feasible(points, normals, friction=friction):
            return False
    return all(
        friction_feasible(
            interface.contacts - com,
            interface.normals,
            friction=interface.friction * FRICTION_SAFETY,
        )
        for interface, com in candidate.loads
    )


def rocking_rise(
    points: np.ndarray,
    com: np.ndarray,
    pivot: np.ndarray,
    terrain: HeightMap | None,
    *,
    tilt_rad: float = ROCK_TILT_RAD,
    directions: int = ROCK_DIRECTIONS,
) -> float:
    """The least that the centre of mass ``com`` (3,) of a rigid body rises (m) when the body is
    tilted by ``tilt_rad`` about a horizontal axis through ``pivot`` (3,), in any of
    ``directions`` directions, and then lowered (or raised) until its underside ``points``
    (n, 3, world, at rest) touch ``terrain`` (None: the ground) again as they do at rest.

    On a plane this is the potential energy barrier (per weight) of rolling the body over by
    ``tilt_rad``: a box on a face must lift its centre of mass over an edge, a stone on a
    rounded contact rolls on with almost none. A placement error tilts a stone by a few
    degrees; one with no barrier rolls away from where it was planned."""

    def clearance(p: np.ndarray) -> np.ndarray:
        below = 0.0 if terrain is None else terrain.heights_at(p[..., :2].reshape(-1, 2))
        return (p[..., 2].reshape(-1) - below).reshape(p.shape[:-1]).min(axis=-1)

    turns = _tilts(tilt_rad, directions)  # (d, 3, 3)
    tilted = pivot + (points - pivot) @ turns.transpose(0, 2, 1)  # (d, n, 3)
    coms = pivot + turns @ (com - pivot)
    # lowered by the clearance it gained (raised when it would penetrate)
    rises = coms[:, 2] - com[2] - (clearance(tilted) - clearance(points[None])[0])
    return float(rises.min())


@functools.lru_cache(maxsize=8)
def _tilts(tilt_rad: float, directions: int) -> np.ndarray:
    """(directions, 3, 3) read-only matrices of the turns by ``tilt_rad`` about horizontal axes
    in ``directions`` directions evenly spaced from x (made once: every rocking barrier uses
    the same)."""
    angles = 2 * np.pi * np.arange(directions) / directions
    axes = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(directions)])
    turns = Rotation.from_rotvec(axes * tilt_rad).as_matrix()
    turns.setflags(write=False)
    return turns


def rises(candidate: Candidate, shape: Shape, tower: Tower) -> list[float]:
    """The rocking barriers (:func:`rocking_rise`, m) of every stone of the tower once the
    candidate is on it, bottom first, the candidate's last.

    The candidate is tilted about its centre of mass, as a placement error tilts it; each
    stone below, with everything it then carries as one body, about the centre of its
    contacts, under that body's centre of mass."""
    pose = candidate.pose
    mass = shape.obj.mass_kg
    out = []
    for k, interface in enumerate(tower.interfaces):
        com = interface.carried_com(mass, pose.position)
        bottom = tower.bottoms[k]
        height = interface.contacts[:, 2].mean() if len(interface.contacts) else bottom[:, 2].min()
        pivot = np.array([com[0], com[1], height])
        out.append(rocking_rise(bottom, com, pivot, tower.levels[k]))
    own = _bottom(pose.transform_points(shape.coarse))
    out.append(rocking_rise(own, pose.position, pose.position, tower.terrain))
    return out


def rocking_ranked(
    found: Sequence[Candidate], shapes: dict[str, Shape], tower: Tower, count: int
) -> list[Candidate]:
    """The first ``count`` of ``found`` (ranked by statics margin) that hold by friction
    (:func:`holds_by_friction`), ranked again by the least of their :func:`rises` (kept in
    their ``extra["rise_mm"]``), the highest barrier first."""
    ranked = []
    for candidate in found:
        if len(ranked) >= count:
            break
        if holds_by_friction(candidate):
            rise = min(rises(candidate, shapes[candidate.obj.id], tower))
            candidate.extra["rise_mm"] = rise * 1000.0
            ranked.append(candidate)
    return sorted(ranked, key=lambda c: -c.extra["rise_mm"])


def candidates(
    shapes: Sequence[Shape],
    tower: Tower,
    *,
    per_orientation: int,
) -> tuple[list[Candidate], int]:
    """Every screened candidate of ``shapes`` on ``tower``, best first, and how many touches
    were evaluated (offsets times orientations)."""
    found: list[Candidate] = []
    touches = 0
    for shape in shapes:
        friction = shape.obj.friction * tower.friction
        for orientation in shape.orientations:
            under = orientation.under
            if tower.terrain is None:
                touches += 1
                c = _screened(
                    shape,
                    orientation,
                    tower,
                    np.zeros(2, dtype=np.int64),
                    0.0,
                    friction=friction,
                )
                if c is not None:
                    found.append(c)
                continue
            offsets = _offsets(tower, under)
            coms = heightmap.com_xy_of(tower.terrain, under, offsets)
            offsets = offsets[_interface_margins(tower, shape.obj.mass_kg, coms) >= MIN_MARGIN_M]
            if len(offsets) == 0:
                continue
            z, gap = heightmap.first_touch(tower.terrain, under, offsets)
            touches += len(offsets)
            proxy = _support_proxy(gap, under.centre_grid)
            best = np.argsort(-proxy, kind="stable")[:per_orientation]
            for k in best:
                if proxy[k] <= 0:
                    continue
                c = _screened(
                    shape,
                    orientation,
                    tower,
                    offsets[k],
                    float(z[k]),
                    friction=friction,
                )
                if c is not None:
                    found.append(c)
    found.sort(key=lambda c: -c.score)
    return found, touches
