"""Statics without physics: where a lowered object comes to rest, and whether it can stay.

Three checks, each a small linear programme or a polygon test (scipy's ``linprog``):

* :func:`rest` settles an object that has just touched the terrain (its first contact found by
  :func:`stackplan.geometry.heightmap.contact_heights`): under a small rotation ``w`` about its
  centre of mass and a drop ``dz``, every underside cell ``i`` keeps a clearance
  ``g_i + dz + w_x y_i - w_y x_i >= 0``; gravity takes the lowest centre of mass, so the rest
  is the programme *minimise dz*. Its optimum lies on (at least) three contacts, and its dual
  values are the normal forces of those contacts (they sum to the weight and their moments
  about the centre of mass vanish), so a bounded optimum holds the centre of mass inside the
  contact polygon; when the tilt needed reaches ``max_tilt_rad`` the object tips off instead.
* :func:`friction_feasible`: can contact forces inside the friction cones (pyramids of
  ``edges`` sides) carry the weight with no net moment? Non-negative least squares finds such
  forces for nearly every stone in a fraction of the programme's time; only when it does not
  is the programme solved.
* :func:`support_margin`: distance from a centre of mass to the edge of the polygon of its
  contacts (positive inside), the margin a placement error eats before the object tips.

Frames: positions relative to the object's centre of mass, z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, nnls
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

from stackplan.planning.polygons import convex_hull_2d, signed_margin

#: :func:`rest` first settles on the cells within this of the terrain at first touch.
NEAR_M = 0.004
#: Forces that :func:`friction_feasible` finds by non-negative least squares balance the
#: weight when their residual is below this: far inside HiGHS's feasibility tolerance (1e-7),
#: so the programme would find them feasible too.
BALANCED_RESIDUAL = 1e-9


@dataclass(frozen=True)
class Rest:
    """An object settled on its contacts by :func:`rest`.

    Attributes
    ----------
    drop_m : float
        How far the centre of mass went down from the first touch (<= 0).
    rotation : Rotation
        The small rotation (world frame, about the centre of mass) it turned.
    contacts : (n,) int
        Indices of the cells within ``contact_tol_m`` of the terrain at rest.
    carriers : (3,) int
        Indices of the three cells that carry the object (a facet of the envelope).
    forces : (3,) float
        Their normal forces as shares of the weight (the programme's duals).
    polygon : (k, 2) float
        The counter-clockwise convex hull of the contacts, x, y relative to the centre of mass.
    margin_m : float
        :func:`support_margin` of the centre of mass over the contacts.
    """

    drop_m: float
    rotation: Rotation
    contacts: np.ndarray
    carriers: np.ndarray
    forces: np.ndarray
    polygon: np.ndarray
    margin_m: float


def support_margin(com_xy: np.ndarray, contacts_xy: np.ndarray) -> float:
    """Signed distance from ``com_xy`` (2,) to the edge of the convex hull of ``contacts_xy``
    (n, 2): positive inside, ``-inf`` without contacts."""
    contacts_xy = np.asarray(contacts_xy, dtype=float).reshape(-1, 2)
    if len(contacts_xy) == 0:
        return -np.inf
    return float(signed_margin(np.asarray(com_xy, dtype=float), convex_hull_2d(contacts_xy)))


def rest(
    gap_m: np.ndarray,
    xy_m: np.ndarray,
    *,
    max_tilt_rad: float,
    contact_tol_m: float,
    band_m: float = 0.02,
) -> Rest | None:
    """Settle an object by a small tilt about its centre of mass (see the module docstring).

    The programme *minimise dz* is solved through its dual: its value is the upper convex
    envelope of the points ``(x_i, y_i, -g_i)`` above the centre of mass, so the facet of their
    convex hull over the origin is the rest: its corners are the contacts, the barycentric
    coordinates of the origin in it the normal forces, and its slope the tilt.

    Parameters
    ----------
    gap_m : (n,) float
        Clearance of each underside cell above the terrain at first touch (>= 0, NaN ignored).
    xy_m : (n, 2) float
        The cells' horizontal positions relative to the centre of mass.
    max_tilt_rad : float
        Largest rotation about x or y that the object may make to come to rest.
    contact_tol_m : float
        Cells this close to the terrain at rest count as contacts.
    band_m : float
        Only cells with a clearance below this can become contacts.

    Returns
    -------
    Rest or None
        None when the object tips past ``max_tilt_rad`` or its centre of mass is not over its
        underside (it would fall off).
    """
    gap_m = np.asarray(gap_m, dtype=float)
    keep = np.isfinite(gap_m) & (gap_m < band_m)
    g, xy = gap_m[keep], np.asarray(xy_m, dtype=float)[keep]
    if len(g) < 3:
        return None
    index = np.flatnonzero(keep)
    lifted = np.column_stack([xy, -g])
    # the cells nearest the terrain carry it nearly always: the envelope of those alone is
    # the rest when every other cell lies below its plane (a hull of far fewer points)
    near = g < NEAR_M
    found = _envelope(lifted, within=near) if near.sum() < len(g) else None
    if found is None:
        found = _envelope(lifted)
    if found is None:
        return None
    slope, dz, carriers, bary, slack = found
    wy, wx = -slope[0], slope[1]
    if max(abs(wx), abs(wy)) >= max_tilt_rad or dz <= -band_m:
        return None
    touching = slack <= contact_tol_m
    polygon = convex_hull_2d(xy[touching])
    return Rest(
        drop_m=dz,
        rotation=Rotation.from_rotvec([wx, wy, 0.0]),
        contacts=index[touching],
        carriers=index[carriers],
        forces=np.clip(bary, 0.0, None),
        polygon=polygon,
        margin_m=float(signed_margin(np.zeros(2), polygon)),
    )


def _envelope(
    lifted: np.ndarray, *, within: np.ndarray | None = None
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray] | None:
    """The facet over the origin of the upper convex envelope of ``lifted`` (n, 3) points, or
    of those ``within`` (a mask) when its plane also lies above every other point.

    Returns its plane's slope (2,) and height at the origin, its three corners (indices into
    ``lifted``), the origin's barycentric coordinates in it and every point's clearance below
    the plane (n,); None when there is none (the points on one line or one plane, the origin
    not over their hull, or a point ``within`` leaves out above the plane)."""
    points = lifted if within is None else lifted[within]
    if len(points) < 3:
        return None
    # a point far below closes the hull, so a flat underside (every cell at one height) is a
    # solid and its top one facet; it is never on the upper envelope
    apex = np.array([[*points[:, :2].mean(axis=0), points[:, 2].min() - 1.0]])
    try:
        hull = ConvexHull(np.vstack([points, apex]))
    except QhullError:  # every cell on one line or one plane: no support around the mass
        return None
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    upper = normals[:, 2] > 1e-9
    if not upper.any():
        return None
    # each upper facet's plane c = dz + s . p; the envelope at the origin is the lowest
    values = -offsets[upper] / normals[upper, 2]
    lowest = float(values.min())
    # coplanar cells split one flat facet into triangles: take the one over the origin
    for facet in np.flatnonzero(upper)[values <= lowest + 1e-9]:
        carriers = hull.simplices[facet]
        if np.any(carriers == len(points)):
            continue
        bary = _barycentric(points[carriers, :2], np.zeros(2))
        if bary is not None and np.all(bary >= -1e-9):
            break
    else:
        return None  # the centre of mass is not over the points' hull
    slope = -normals[facet, :2] / normals[facet, 2]
    slack = lowest + lifted[:, :2] @ slope - lifted[:, 2]
    if within is not None:
        if slack.min() < -1e-12:
            return None
        carriers = np.flatnonzero(within)[carriers]
    return slope, lowest, carriers, bary, slack


def _barycentric(triangle: np.ndarray, point: np.ndarray) -> np.ndarray | None:
    """(3,) barycentric coordinates of ``point`` in ``triangle`` (3, 2), None if degenerate."""
    a, b, c = triangle
    m = np.column_stack([b - a, c - a])
    if abs(np.linalg.det(m)) < 1e-14:
        return None
    u, v = np.linalg.solve(m, point - a)
    return np.array([1.0 - u - v, u, v])


def friction_feasible(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    friction: float,
    edges: int = 8,
) -> bool:
    """Can forces at ``points`` (n, 3, relative to the centre of mass), each inside its friction
    cone about ``normals`` (n, 3, pointing into the object) with coefficient ``friction``,
    balance the object's weight with no net moment?

    The programme of :func:`cone_equations` decides; forces that non-negative least squares
    find (:func:`_balanced`) decide it first for nearly every stone, at a fraction of its cost."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return False
    a_eq, b_eq = cone_equations(points, normals, friction=friction, edges=edges)
    if _balanced(a_eq, b_eq):
        return True
    res = linprog(np.zeros(a_eq.shape[1]), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return bool(res.status == 0)


def cone_equations(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    friction: float,
    edges: int = 8,
) -> tuple[np.ndarray, np.ndarray]:
    """The balance of :func:`friction_feasible` as equations ``a_eq @ x == b_eq`` in weights
    ``x >= 0`` of the friction cones' edges (their force per unit weight).

    Returns
    -------
    a_eq : (6, n * edges) float
        Force (rows 0-2) and moment about the centre of mass (rows 3-5) of each edge.
    b_eq : (6,) float
        The weight's: a unit force up and no moment.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    helper = np.where(np.abs(normals[:, [2]]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    angles = 2 * np.pi * np.arange(edges) / edges
    # (n, edges, 3) generators of each cone
    gens = normals[:, None, :] + friction * (
        np.cos(angles)[None, :, None] * t1[:, None, :]
        + np.sin(angles)[None, :, None] * t2[:, None, :]
    )
    forces = gens.reshape(-1, 3)
    moments = np.cross(np.repeat(points, edges, axis=0), forces)
    a_eq = np.vstack([forces.T, moments.T])
    b_eq = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    return a_eq, b_eq


def _balanced(a_eq: np.ndarray, b_eq: np.ndarray) -> bool:
    """Do non-negative least squares find weights ``x >= 0`` with ``a_eq @ x == b_eq`` (each
    equation to within :data:`BALANCED_RESIDUAL`)? A certificate that the programme of
    :func:`friction_feasible` is feasible; False says nothing (the programme decides)."""
    try:
        weights, _ = nnls(a_eq, b_eq)
    except RuntimeError:  # its iteration limit: let the programme decide
        return False
    residual = float(np.abs(a_eq @ weights - b_eq).max())
    return bool(weights.min() >= 0.0 and residual <= BALANCED_RESIDUAL)
