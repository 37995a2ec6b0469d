"""The statics screen: contact polygons, friction cones and the rest programme."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from stackplan.planning.statics import (
    _balanced,
    cone_equations,
    friction_feasible,
    rest,
    support_margin,
)

SQUARE = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]])


def _face(half: float, centre=(0.0, 0.0), step: float = 0.005) -> np.ndarray:
    xs = np.arange(-half, half + 1e-9, step)
    g = np.stack(np.meshgrid(xs, xs, indexing="ij"), axis=-1).reshape(-1, 2)
    return g + np.asarray(centre)


def test_a_centred_box_has_its_half_width_as_margin():
    assert support_margin(np.zeros(2), SQUARE) == pytest.approx(0.05)


def test_a_box_beyond_its_edge_is_refused():
    # a 10 cm box whose centre of mass is 6 cm off the centre of its 10 cm support
    assert support_margin(np.array([0.06, 0.0]), SQUARE) < 0
    # resting on a ledge that ends 1 cm short of its centre of mass, it tips off
    cells = _face(0.05)
    gap = np.where(cells[:, 0] < -0.01, 0.0, 0.5)  # only the part beyond x < -1 cm touches
    assert rest(gap, cells, max_tilt_rad=np.radians(15), contact_tol_m=0.001) is None


def test_a_centred_box_is_accepted_with_its_face_as_contacts():
    cells = _face(0.05)
    settled = rest(np.zeros(len(cells)), cells, max_tilt_rad=np.radians(15), contact_tol_m=0.001)
    assert settled is not None
    assert settled.margin_m == pytest.approx(0.05, abs=1e-6)
    assert settled.rotation.magnitude() == pytest.approx(0.0, abs=1e-9)
    assert settled.forces.sum() == pytest.approx(1.0)


def test_rest_tilts_onto_the_lower_side_and_its_forces_balance():
    # a stone touching first at one corner of a slightly tilted support rolls onto it
    cells = _face(0.05)
    gap = 0.002 * (cells[:, 0] + 0.05) / 0.1  # 2 mm higher clearance at +x
    settled = rest(gap, cells, max_tilt_rad=np.radians(15), contact_tol_m=0.0005)
    assert settled is not None and settled.margin_m > 0.04
    forces = settled.forces
    xy = cells[settled.carriers]
    assert forces.sum() == pytest.approx(1.0)
    assert np.allclose(forces @ xy, 0.0, atol=1e-9)  # no moment about the centre of mass
    # its support polygon is the hull of its contacts, the margin measured in it
    hull = cells[settled.contacts]
    assert np.all(np.abs(settled.polygon).max(axis=0) <= np.abs(hull).max(axis=0) + 1e-12)
    assert support_margin(np.zeros(2), hull) == pytest.approx(settled.margin_m)


def _wedge(slope_deg: float):
    """Four corner contacts of a block on a plane tilted about y, normals into the block."""
    slope = np.radians(slope_deg)
    normal = np.array([-np.sin(slope), 0.0, np.cos(slope)])
    along = np.array([np.cos(slope), 0.0, np.sin(slope)])
    side = np.array([0.0, 1.0, 0.0])
    centre = -0.02 * normal
    points = np.array(
        [centre + a * 0.05 * along + b * 0.05 * side for a in (-1, 1) for b in (-1, 1)]
    )
    return points, np.tile(normal, (4, 1))


def test_a_block_on_a_gentle_slope_holds_by_friction():
    points, normals = _wedge(20.0)
    assert friction_feasible(points, normals, friction=0.5)  # tan 20 = 0.36 < 0.5


def test_a_friction_limited_wedge_slides():
    points, normals = _wedge(35.0)
    assert not friction_feasible(points, normals, friction=0.5)  # tan 35 = 0.70 > 0.5
    assert friction_feasible(points, normals, friction=0.8)


def test_no_contacts_hold_nothing():
    assert not friction_feasible(np.zeros((0, 3)), np.zeros((0, 3)), friction=1.0)
    assert support_margin(np.zeros(2), np.zeros((0, 2))) == -np.inf


def _programme_feasible(points: np.ndarray, normals: np.ndarray, friction: float) -> bool:
    """The plain reference: the programme of :func:`friction_feasible` solved by HiGHS."""
    a_eq, b_eq = cone_equations(points, normals, friction=friction)
    res = linprog(np.zeros(a_eq.shape[1]), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return bool(res.status == 0)


def test_the_least_squares_shortcut_agrees_with_the_programme():
    rng = np.random.default_rng(7)
    answers = []
    for _ in range(60):
        n = int(rng.integers(3, 12))
        points = rng.normal(scale=0.03, size=(n, 3))
        points[:, 2] = -np.abs(points[:, 2]) - 0.01  # below the centre of mass
        normals = np.column_stack([rng.normal(scale=0.4, size=(n, 2)), np.ones(n)])
        friction = float(rng.uniform(0.1, 0.9))
        fast = friction_feasible(points, normals, friction=friction)
        assert fast == _programme_feasible(points, normals, friction)
        answers.append(fast)
    assert any(answers) and not all(answers)  # both kinds of answer were checked


def test_the_shortcut_certifies_only_balanced_forces():
    a_eq = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert _balanced(a_eq, np.array([0.5, 2.0]))
    assert not _balanced(a_eq, np.array([-0.5, 2.0]))  # needs a negative weight
