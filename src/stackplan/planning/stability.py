"""A cost that measures how stable a placement is, not only how large its contact is.

The paper scores a valid pose by ``beta1 / A + beta2 * E`` (support area, kinetic energy).
A large contact area does not keep a rock up when its centre of mass sits near the edge of that
area, and after settling the kinetic energy is zero for every valid pose. This module replaces it
by terms that measure the distance to failure, each scaled to [0, 1] so the weights read as
priorities:

.. math::

    C = w_m\\,h(m_{new}/s) + w_s\\,h(m_{sub}/s) + w_t\\,(\\theta/\\theta_f)^2
        + w_d\\,\\min(1, \\delta/\\delta_0) + w_r\\,\\min(1, \\rho/\\rho_0)
        + w_q\\,(1 - q_{top}) + w_o\\,o

- :math:`m_{new}`: margin of the new object's centre of mass inside its polygon of support
  (the convex hull of its contact points, projected on the horizontal plane): the horizontal
  push, in metres, that tips it. :math:`h(x) = \\mathrm{clip}(1 - x, 0, 2)`, so margins beyond
  the scale :math:`s` earn nothing more and a centre of mass outside costs up to 2.
- :math:`m_{sub}`: the smallest margin, over every interface below the new object, of the
  centre of mass of everything above that interface inside that interface's polygon. A rock
  that is stable on its own can still tip the whole upper tower over a lower edge.
- :math:`\\theta`: normal-force-weighted tilt of the contact normals under the new object;
  :math:`\\theta_f = \\arctan\\mu` is the friction angle where it would slide, with
  :math:`\\mu` the *pair's* coefficient: pybullet multiplies the two bodies' coefficients,
  so two stones of 0.4 slide on 9 degrees.
- :math:`\\delta`: the largest displacement of any object already in the tower while the new
  one was released (the tower's own answer to the new load); :math:`\\delta_0` its scale.
- :math:`\\rho`: how much the new object rotated between release and rest. A rock that rocks
  far to find its rest was placed where a small error sends it elsewhere.
- :math:`q_{top} \\in [0, 1]`: the quality of the new top as a base for the next object: the
  radius of the largest circle inside its top patch over a reference radius, times
  ``1 - tilt / max_tilt``.
- :math:`o \\in [0, 1]`: the share of the remaining objects larger (by volume) than the new one:
  large stones low.

The same formula scores candidates before any physics (:func:`predicted_terms`), with the
terms that need a simulation replaced by their geometric predictions; that ranking decides
which candidates are worth simulating.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from stackplan import paramcheck
from stackplan.planning.polygons import signed_margin
from stackplan.planning.resting import SurfacePatch


@dataclass(frozen=True)
class StabilityWeights:
    """Weights and scales of the stability cost (see the module docstring for the formula)."""

    margin: float = field(default=1.0, metadata={"help": "weight of the new object's margin"})
    substack: float = field(default=1.0, metadata={"help": "weight of the sub-stack margins"})
    tilt: float = field(default=0.5, metadata={"help": "weight of the contact-normal tilt"})
    shift: float = field(default=0.5, metadata={"help": "weight of the tower's displacement"})
    rock: float = field(default=0.25, metadata={"help": "weight of the new object's rocking"})
    top: float = field(default=1.0, metadata={"help": "weight of the new top's quality"})
    order: float = field(default=0.5, metadata={"help": "weight of the large-stones-low prior"})
    margin_scale_m: float = field(
        default=0.01, metadata={"help": "margin beyond which no more credit is given"}
    )
    shift_scale_m: float = field(
        default=0.002, metadata={"help": "tower displacement that costs the full shift weight"}
    )
    rock_scale_deg: float = field(
        default=15.0, metadata={"help": "rotation while settling that costs the full rock weight"}
    )
    top_radius_m: float = field(
        default=0.03, metadata={"help": "inscribed radius of a top patch that counts as perfect"}
    )
    top_max_tilt_deg: float = field(
        default=10.0, metadata={"help": "top tilt at which the top quality falls to zero"}
    )

    def __post_init__(self) -> None:
        paramcheck.numbers(self, [f.name for f in fields(self)])
        paramcheck.numbers(
            self,
            (
                "margin_scale_m",
                "shift_scale_m",
                "rock_scale_deg",
                "top_radius_m",
                "top_max_tilt_deg",
            ),
            strict=True,
        )


@dataclass(frozen=True)
class StabilityTerms:
    """The raw quantities the cost is made of (SI units, radians).

    Attributes
    ----------
    margin_m : float
        Margin of the new object's centre of mass in its polygon of support.
    substack_margin_m : float
        Smallest margin of a sub-stack's centre of mass over the interfaces below; ``inf`` when
        there is none (the first object).
    tilt_rad : float
        Force-weighted tilt of the contact normals under the new object.
    friction : float
        Friction coefficient of the contact, the product of the two bodies' coefficients as
        the physics engine combines them (sets the friction angle).
    shift_m : float
        Largest displacement of a tower object during the release.
    rock_rad : float
        Rotation of the new object between release and rest.
    top_quality : float
        Quality of the new top, in [0, 1].
    order : float
        Share of the remaining objects larger than the new one, in [0, 1].
    """

    margin_m: float
    substack_margin_m: float
    tilt_rad: float
    friction: float
    shift_m: float
    rock_rad: float
    top_quality: float
    order: float

    def as_dict(self) -> dict[str, float]:
        return {k: (float(v) if np.isfinite(v) else None) for k, v in asdict(self).items()}


def _hinge(margin_m: float, scale_m: float) -> float:
    if not np.isfinite(margin_m):
        return 0.0
    return float(np.clip(1.0 - margin_m / scale_m, 0.0, 2.0))


def cost_breakdown(terms: StabilityTerms, weights: StabilityWeights) -> dict[str, float]:
    """Each weighted term of the cost, by name (their sum is :func:`stability_cost`)."""
    friction_angle = float(np.arctan(max(terms.friction, 1e-3)))
    return {
        "margin": weights.margin * _hinge(terms.margin_m, weights.margin_scale_m),
        "substack": weights.substack * _hinge(terms.substack_margin_m, weights.margin_scale_m),
        "tilt": weights.tilt * min(4.0, (terms.tilt_rad / friction_angle) ** 2),
        "shift": weights.shift * min(1.0, terms.shift_m / weights.shift_scale_m),
        "rock": weights.rock * min(1.0, np.degrees(terms.rock_rad) / weights.rock_scale_deg),
        "top": weights.top * (1.0 - float(np.clip(terms.top_quality, 0.0, 1.0))),
        "order": weights.order * float(np.clip(terms.order, 0.0, 1.0)),
    }


def stability_cost(terms: StabilityTerms, weights: StabilityWeights) -> float:
    """The stability cost of a placement (lower is better); see the module docstring."""
    return float(sum(cost_breakdown(terms, weights).values()))


def top_quality(patch: SurfacePatch, weights: StabilityWeights) -> float:
    """How good a base ``patch`` makes for the next object, in [0, 1].

    The radius of the largest circle inside the patch (the margin a centre of mass placed at
    its centre would have) over ``weights.top_radius_m``, capped at 1, times
    ``1 - tilt / top_max_tilt``.
    """
    radius = patch.inner_radius_m
    level = 1.0 - patch.tilt_rad / np.radians(weights.top_max_tilt_deg)
    return float(np.clip(radius / weights.top_radius_m, 0.0, 1.0) * np.clip(level, 0.0, 1.0))


def order_share(volume_m3: float, remaining_volumes_m3: Sequence[float]) -> float:
    """Share of the other remaining objects whose volume exceeds ``volume_m3``, in [0, 1]."""
    others = np.asarray(remaining_volumes_m3, dtype=float)
    if len(others) == 0:
        return 0.0
    return float(np.mean(others > volume_m3 * (1.0 + 1e-9)))


def substack_margins(
    masses_kg: np.ndarray, coms_xy: np.ndarray, interfaces: Sequence[np.ndarray]
) -> np.ndarray:
    """Margin of the centre of mass of everything above each interface, inside that interface.

    Parameters
    ----------
    masses_kg : (n,) float
        Masses of the tower's objects, bottom first (the new object last).
    coms_xy : (n, 2) float
        Horizontal positions of their centres of mass.
    interfaces : sequence of (k, 2) float
        ``interfaces[i]`` is the polygon of support under object ``i`` (its contacts with the
        ground or the objects below), for ``i < n``; it carries objects ``i .. n-1``.

    Returns
    -------
    (len(interfaces),) float
        Signed margins, metres (positive: the sub-stack's centre of mass is inside).
    """
    masses = np.asarray(masses_kg, dtype=float)
    coms = np.asarray(coms_xy, dtype=float).reshape(-1, 2)
    # centre of mass of objects i..n-1, for every i, by suffix sums
    weight = np.cumsum(masses[::-1])[::-1]
    moment = np.cumsum((masses[:, None] * coms)[::-1], axis=0)[::-1]
    above = moment / weight[:, None]
    return np.array(
        [signed_margin(above[i], polygon) for i, polygon in enumerate(interfaces)], dtype=float
    )


def contact_tilt(normals: np.ndarray, forces: np.ndarray) -> float:
    """Normal-force-weighted angle between contact normals and the vertical, radians.

    Parameters
    ----------
    normals : (n, 3) float
        Unit contact normals pointing up into the supported object.
    forces : (n,) float
        Normal force of each contact (uniform weights when they sum to zero).
    """
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    if len(normals) == 0:
        return float(np.pi / 2)
    forces = np.clip(np.asarray(forces, dtype=float).reshape(-1), 0.0, None)
    weights = forces if forces.sum() > 0 else np.ones(len(normals))
    angles = np.arccos(np.clip(np.abs(normals[:, 2]), 0.0, 1.0))
    return float(np.average(angles, weights=weights))
