"""Candidate placements from resting poses, ranked by geometry before any physics.

A candidate is an object in one of its stable resting poses, turned by a yaw about the vertical,
optionally tilted so that its base is parallel to the tower's top patch, with its centre of mass
over a chosen point near that patch. Before anything is simulated, each candidate is scored
with the stability cost (:mod:`stackplan.planning.stability`) on *predicted* terms:

- margin of the new object: with the ``"landing"`` predictor, the object is lowered onto a
  height map of the tower (:mod:`stackplan.planning.landing`) and the margin of its centre of
  mass in the predicted polygon of support is used, bounded by the tip test (tipped a few
  degrees about its contact, does the centre of mass rise?), which sees rolling; with the
  ``"flat"`` predictor base and top are treated as planes, and for convex polygons the margin
  in (base + offset) intersected with the top patch is the smaller of the base's own margin
  and the target's margin in the top patch;
- sub-stack margins with the new mass at the target point, over the interfaces measured so far;
- contact tilt: the slope under the predicted contact (landing) or of the top patch (flat),
  against the friction angle of the pair (the engine multiplies the two coefficients);
  shift and rocking: zero;
- top quality of the resting pose's top, and the large-stones-low share.

For every (object, resting pose, yaw, tilt) the best of a small grid of target points around
the top patch's Chebyshev centre is kept; the best-ranked of those go to physics, a few per
object so that several objects are tried.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.planning.landing import HeightField, land, substack_tip_margins, tip_margin
from stackplan.planning.polygons import chebyshev_centre, signed_margin
from stackplan.planning.release import TowerState
from stackplan.planning.resting import RestingPose
from stackplan.planning.stability import (
    StabilityTerms,
    StabilityWeights,
    order_share,
    stability_cost,
    substack_margins,
    top_quality,
)

Alignment = Literal["level", "top", "both"]

#: Costs closer than this are a tie; the target nearer the top patch's centre wins it.
_TIE = 1e-3
Predictor = Literal["landing", "flat"]


@dataclass(frozen=True)
class CandidateParams:
    """How candidates are proposed, predicted and chosen for physics, per layer.

    Attributes
    ----------
    poses_per_object : int
        Resting poses considered per object (most probable first).
    free_orientations : int
        Orientations drawn uniformly over SO(3) per object (once per search), tried besides
        the resting poses: a dent can sit on a bump (see
        :func:`~stackplan.planning.resting.free_poses`).
    yaws : int
        Yaw angles per (object, resting pose), evenly spaced from a random start.
    offsets : int
        Target points per side of the square grid around the top patch's centre.
    offset_step_m : float
        Spacing of that grid.
    simulated : int
        Candidates released in physics per layer (the best predicted first).
    per_object : int
        At most this many of them per object.
    alignment : {"level", "top", "both"}
        Lower the object level ("level"), tilted so its base is parallel to the top patch
        ("top"), or propose both.
    predictor : {"landing", "flat"}
        How the margin is predicted before physics (see the module docstring).
    band_m : float
        Landing: points this close to touching count as support.
    tip_deg : float
        Landing: the predicted margin is also bounded by the tip test
        (:func:`~stackplan.planning.landing.tip_margin`) at this angle, which sees rolling
        on curved contacts; 0 switches it off.
    load_share, load_height_m : float
        The sub-stack tip tests carry a load on the new top (``load_share`` times the mean
        mass of the stones still to place, its centre ``load_height_m`` above the top patch):
        a base that rocks under the next stones is a poor base even if it stands alone.
    """

    poses_per_object: int = field(default=4, metadata={"help": "resting poses per object"})
    free_orientations: int = field(
        default=0, metadata={"help": "random orientations per object, besides resting poses"}
    )
    yaws: int = field(default=8, metadata={"help": "yaw angles per resting pose"})
    offsets: int = field(default=5, metadata={"help": "target grid points per side"})
    offset_step_m: float = field(default=0.008, metadata={"help": "target grid spacing"})
    simulated: int = field(default=12, metadata={"help": "candidates simulated per layer"})
    per_object: int = field(default=3, metadata={"help": "simulated candidates per object"})
    alignment: Alignment = field(
        default="top", metadata={"help": "lower level, aligned with the top patch, or both"}
    )
    predictor: Predictor = field(
        default="landing", metadata={"help": "margin prediction: 'landing' or 'flat'"}
    )
    band_m: float = field(default=0.002, metadata={"help": "landing contact band"})
    tip_deg: float = field(
        default=4.0, metadata={"help": "landing: tip test angle (0: polygon margin only)"}
    )
    load_share: float = field(
        default=1.0,
        metadata={"help": "tip test load on the new top, in mean remaining stones (0: none)"},
    )
    load_height_m: float = field(
        default=0.03, metadata={"help": "height of that load's centre of mass over the top"}
    )

    def __post_init__(self) -> None:
        paramcheck.integers(
            self, ("poses_per_object", "yaws", "offsets", "simulated", "per_object"), minimum=1
        )
        paramcheck.integers(self, ("free_orientations",))
        paramcheck.numbers(self, ("offset_step_m", "band_m"), strict=True)
        paramcheck.numbers(self, ("tip_deg",), maximum=30.0, strict_maximum=True)
        paramcheck.numbers(self, ("load_share", "load_height_m"))
        paramcheck.one_of(self, "alignment", ("level", "top", "both"))
        paramcheck.one_of(self, "predictor", ("landing", "flat"))
        paramcheck.typed(self)


@dataclass(frozen=True)
class Candidate:
    """One proposed placement.

    Attributes
    ----------
    object_id : str
    resting : RestingPose
    yaw_rad : float
    aligned : bool
        Tilted to lie parallel to the top patch.
    rotation : Rotation
        Object frame to world frame.
    target_xy : (2,) float
        Where the centre of mass goes.
    predicted : StabilityTerms
    predicted_cost : float
    """

    object_id: str
    resting: RestingPose
    yaw_rad: float
    aligned: bool
    rotation: Rotation
    target_xy: np.ndarray
    predicted: StabilityTerms
    predicted_cost: float

    def moved(self, *, yaw_rad: float, target_xy: np.ndarray) -> Candidate:
        """The same candidate turned to ``yaw_rad`` with its centre of mass over ``target_xy``."""
        level = Rotation.from_euler("z", self.yaw_rad) * self.resting.rotation
        tilt = self.rotation * level.inv()
        return Candidate(
            object_id=self.object_id,
            resting=self.resting,
            yaw_rad=float(yaw_rad),
            aligned=self.aligned,
            rotation=orientation(self.resting, yaw_rad, tilt),
            target_xy=np.asarray(target_xy, dtype=float),
            predicted=self.predicted,
            predicted_cost=self.predicted_cost,
        )


def tilt_to(normal: np.ndarray) -> Rotation:
    """The smallest rotation taking the vertical +z onto ``normal`` (3,)."""
    normal = np.asarray(normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    axis = np.cross([0.0, 0.0, 1.0], normal)
    sine = float(np.linalg.norm(axis))
    if sine < 1e-12:
        return Rotation.identity()
    angle = float(np.arctan2(sine, normal[2]))
    return Rotation.from_rotvec(axis / sine * angle)


def orientation(resting: RestingPose, yaw_rad: float, tilt: Rotation) -> Rotation:
    """Object-to-world rotation: rest pose, then yaw about the vertical, then ``tilt``."""
    return tilt * Rotation.from_euler("z", yaw_rad) * resting.rotation


def target_grid(state: TowerState, params: CandidateParams) -> np.ndarray:
    """(m, 2) target points: the top patch's Chebyshev centre first, then a square grid
    around it (the origin alone for the ground)."""
    if state.top is None:
        return np.zeros((1, 2))
    centre, _ = chebyshev_centre(state.top.polygon_xy)
    half = (params.offsets - 1) / 2.0
    steps = (np.arange(params.offsets) - half) * params.offset_step_m
    gx, gy = np.meshgrid(steps, steps, indexing="ij")
    grid = centre + np.column_stack([gx.ravel(), gy.ravel()])
    order = np.argsort(np.linalg.norm(grid - centre, axis=1), kind="stable")
    return grid[order]


def propose(
    state: TowerState,
    remaining: Sequence[ObjectDef],
    resting: Mapping[str, Sequence[RestingPose]],
    *,
    tower_masses_kg: np.ndarray,
    heightmap: HeightField,
    points: Mapping[str, np.ndarray],
    support_friction: float,
    params: CandidateParams,
    weights: StabilityWeights,
    rng: np.random.Generator,
) -> list[Candidate]:
    """Candidates for the next layer on ``state``, ranked by predicted cost (best first).

    Parameters
    ----------
    state : TowerState
    remaining : sequence of ObjectDef
        Objects not yet in the tower.
    resting : mapping of object id to the orientations to try (its resting poses, the most
        probable ``poses_per_object`` of them, and any free orientations)
    tower_masses_kg : (n,) float
        Masses of the tower's objects, bottom first.
    heightmap : HeightMap or LayeredHeightMap
        Top of the tower (for the landing predictor).
    points : mapping of object id to (p, 3) float
        Surface points of each object (the tower's and the remaining ones), object frame (for
        the landing predictor).
    support_friction : float
        Friction coefficient of what the candidate lands on (the top object, or the ground).
        The physics engine combines two bodies' coefficients by multiplying them, so two
        stones of 0.4 grip like 0.16 (they slide on a slope steeper than 9 degrees).
    params : CandidateParams
    weights : StabilityWeights
    rng : numpy.random.Generator
        Draws the yaw phases.

    Returns
    -------
    list of Candidate
        The ones worth simulating, ``params.simulated`` at most, best predicted first.
    """
    volumes = {obj.id: obj.volume_m3 for obj in remaining}
    on_ground = state.top is None
    targets = target_grid(state, params)
    coms = np.array([p.position[:2] for p in state.poses]).reshape(-1, 2)
    if on_ground:
        top_tilt = 0.0
        tilts = [(False, Rotation.identity())]
        top_margin = np.full(len(targets), np.inf)
    else:
        top_tilt = state.top.tilt_rad
        aligned = (True, tilt_to(state.top.normal))
        level = (False, Rotation.identity())
        tilts = {"level": [level], "top": [aligned], "both": [aligned, level]}[params.alignment]
        top_margin = np.array([signed_margin(t, state.top.polygon_xy) for t in targets])

    ranked: list[tuple[float, int, Candidate]] = []
    for obj in remaining:
        others = [v for k, v in volumes.items() if k != obj.id]
        order = order_share(obj.volume_m3, others)
        masses = np.append(tower_masses_kg, obj.mass_kg)
        substack = np.array(
            [
                substack_margins(masses, np.vstack([coms, t]), state.interfaces).min(initial=np.inf)
                for t in targets
            ]
        )
        for pose in resting[obj.id]:
            quality = top_quality(pose.top, weights)
            phase = float(rng.uniform(0.0, 2.0 * np.pi))
            for k in range(params.yaws):
                yaw = phase + 2.0 * np.pi * k / params.yaws
                for aligned_flag, tilt in tilts:
                    rotation = orientation(pose, yaw, tilt)
                    if params.predictor == "landing":
                        landings = land(
                            rotation.apply(points[obj.id]),
                            targets,
                            heightmap,
                            band_m=params.band_m,
                        )
                        margins = np.array(
                            [
                                -np.inf if (a.on_ground and not on_ground) else a.margin_m
                                for a in landings
                            ]
                        )
                        slopes = np.array([a.tilt_rad for a in landings])
                    else:
                        margins = np.minimum(pose.base_margin_m, top_margin)
                        slopes = np.full(len(targets), top_tilt)
                    best: tuple[float, int, StabilityTerms] | None = None
                    for index, target_margin in enumerate(margins):
                        terms = StabilityTerms(
                            margin_m=float(target_margin),
                            substack_margin_m=float(substack[index]),
                            tilt_rad=float(slopes[index]),
                            friction=obj.friction * support_friction,
                            shift_m=0.0,
                            rock_rad=0.0,
                            top_quality=quality,
                            order=order,
                        )
                        cost = stability_cost(terms, weights)
                        if best is None or cost < best[0] - _TIE:
                            best = (cost, index, terms)
                    assert best is not None
                    cost, index, terms = best
                    if params.predictor == "landing" and params.tip_deg > 0:
                        # the polygon cannot see rolling: tip the landed candidate
                        tipped = tip_margin(
                            rotation.apply(points[obj.id]),
                            targets[index],
                            heightmap,
                            tip_rad=np.radians(params.tip_deg),
                            band_m=params.band_m,
                        )
                        terms = dataclasses.replace(
                            terms, margin_m=float(min(terms.margin_m, tipped))
                        )
                        cost = stability_cost(terms, weights)
                    candidate = Candidate(
                        object_id=obj.id,
                        resting=pose,
                        yaw_rad=yaw,
                        aligned=aligned_flag,
                        rotation=rotation,
                        target_xy=targets[index].copy(),
                        predicted=terms,
                        predicted_cost=cost,
                    )
                    ranked.append((cost, len(ranked), candidate))
    ranked.sort(key=lambda item: (item[0], item[1]))
    if params.predictor == "landing" and params.tip_deg > 0:
        ranked = _tip_substacks(
            ranked, state, heightmap, points, tower_masses_kg, remaining, params, weights
        )
    chosen: list[Candidate] = []
    per_object: dict[str, int] = {}
    for _, _, candidate in ranked:
        if per_object.get(candidate.object_id, 0) >= params.per_object:
            continue
        chosen.append(candidate)
        per_object[candidate.object_id] = per_object.get(candidate.object_id, 0) + 1
        if len(chosen) >= params.simulated:
            break
    return chosen


def future_load(remaining: Sequence[ObjectDef], placed: str, params: CandidateParams) -> float:
    """Mass of the virtual load the tip tests put on the new top (see ``load_share``)."""
    others = [o.mass_kg for o in remaining if o.id != placed]
    return params.load_share * float(np.mean(others)) if others else 0.0


def load_position(top_xy: np.ndarray, top_height_m: float, params: CandidateParams) -> np.ndarray:
    """(3,) where the virtual load's centre of mass sits, over a top at ``top_xy``."""
    return np.array([top_xy[0], top_xy[1], top_height_m + params.load_height_m])


def _tip_substacks(
    ranked: list[tuple[float, int, Candidate]],
    state: TowerState,
    heightmap: HeightField,
    points: Mapping[str, np.ndarray],
    tower_masses_kg: np.ndarray,
    remaining: Sequence[ObjectDef],
    params: CandidateParams,
    weights: StabilityWeights,
) -> list[tuple[float, int, Candidate]]:
    """Re-rank the best ``3 * simulated`` candidates with the tip test of every sub-stack.

    A candidate that lands well can still make the stones below it roll on their own curved
    contacts, and a stone that stands well alone can still rock under the next ones: each
    interface's sub-stack, candidate and a virtual load on its top included
    (:func:`future_load`), is tipped as one body. The candidate's own interface counts too.
    """
    shortlist = ranked[: 3 * params.simulated]
    masses = {obj.id: obj.mass_kg for obj in remaining}
    tower_points = [
        pose.rotation.apply(points[i])
        for i, pose in zip(state.object_ids, state.poses, strict=True)
    ]
    tower_xyz = np.array([pose.position for pose in state.poses]).reshape(-1, 3)
    supports = [state.support(i) for i in range(state.count)]
    out = []
    for _, order, candidate in shortlist:
        mine = candidate.rotation.apply(points[candidate.object_id])
        landed = land(mine, candidate.target_xy[None], heightmap, band_m=params.band_m)[0]
        xyz = np.append(candidate.target_xy, landed.com_height_m)
        top = candidate.resting.top
        centre, _ = chebyshev_centre(top.polygon_xy)
        turned = Rotation.from_euler("z", candidate.yaw_rad).apply([*centre, 0.0])[:2]
        load = load_position(xyz[:2] + turned, xyz[2] + top.height_m, params)
        margins = substack_tip_margins(
            [*tower_points, mine],
            np.vstack([tower_xyz, xyz]),
            np.append(tower_masses_kg, masses[candidate.object_id]),
            [*supports, heightmap],
            tip_rad=np.radians(params.tip_deg),
            band_m=params.band_m,
            load_kg=future_load(remaining, candidate.object_id, params),
            load_xyz=load,
        )
        terms = dataclasses.replace(
            candidate.predicted,
            substack_margin_m=float(min(candidate.predicted.substack_margin_m, margins.min())),
        )
        cost = stability_cost(terms, weights)
        out.append(
            (cost, order, dataclasses.replace(candidate, predicted=terms, predicted_cost=cost))
        )
    out.sort(key=lambda item: (item[0], item[1]))
    return out + ranked[len(shortlist) :]
