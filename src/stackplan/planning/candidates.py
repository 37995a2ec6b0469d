"""Candidate placements from resting poses, ranked by geometry before any physics.

A candidate is an object in one of its stable resting poses, turned by a yaw about the vertical,
optionally tilted so its base lies flat on the tower's top patch, with its centre of mass over a
chosen point of that patch. Before simulating anything, each candidate is scored with the
stability cost (:mod:`stackplan.planning.stability`) on *predicted* terms, treating the base and
the top as flat:

- margin of the new object: for convex polygons, the distance from the centre of mass to the
  edge of (base + offset) intersected with the top patch is the smaller of the base's own margin
  and the distance from the target point to the edge of the top patch;
- sub-stack margins with the new mass at the target point, over the interfaces measured so far;
- contact tilt: the tilt of the top patch; shift and rocking: zero;
- top quality of the resting pose's top, and the large-stones-low share.

The target point is chosen per object (its mass changes the sub-stack margins) among the
Chebyshev centre of the top patch and points sampled inside it, minimising the predicted margin
terms of the cost.
Only the best-ranked candidates go to physics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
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


@dataclass(frozen=True)
class CandidateParams:
    """How many candidates are proposed and simulated per layer.

    Attributes
    ----------
    poses_per_object : int
        Resting poses considered per object (most probable first).
    yaws : int
        Yaw angles tried per (object, resting pose) in physics, evenly spaced from a random
        start; they alternate between the best predicted target point and the top patch's
        centre.
    simulated : int
        Candidates released in physics per layer (the best predicted first).
    per_object : int
        At most this many of them per object, so several objects are tried.
    target_samples : int
        Points of the top patch sampled when choosing where the centre of mass goes.
    alignment : {"level", "top", "both"}
        Drop the object level ("level"), tilted so its base is parallel to the top patch
        ("top"), or propose both.
    """

    poses_per_object: int = field(default=4, metadata={"help": "resting poses per object"})
    yaws: int = field(default=2, metadata={"help": "yaw angles per resting pose"})
    simulated: int = field(default=12, metadata={"help": "candidates simulated per layer"})
    per_object: int = field(default=4, metadata={"help": "simulated candidates per object"})
    target_samples: int = field(
        default=32, metadata={"help": "top-patch points searched for the target"}
    )
    alignment: Alignment = field(
        default="top", metadata={"help": "drop level, aligned with the top patch, or both"}
    )

    def __post_init__(self) -> None:
        for name in ("poses_per_object", "yaws", "simulated", "per_object"):
            if getattr(self, name) < 1:
                raise ParameterError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.target_samples < 0:
            raise ParameterError(f"target_samples must be >= 0, got {self.target_samples}")
        if self.alignment not in ("level", "top", "both"):
            raise ParameterError(
                f"alignment must be 'level', 'top' or 'both', got {self.alignment!r}"
            )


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
        return Candidate(
            object_id=self.object_id,
            resting=self.resting,
            yaw_rad=float(yaw_rad),
            aligned=self.aligned,
            rotation=orientation(self.resting, yaw_rad, self._tilt()),
            target_xy=np.asarray(target_xy, dtype=float),
            predicted=self.predicted,
            predicted_cost=self.predicted_cost,
        )

    def _tilt(self) -> Rotation:
        level = Rotation.from_euler("z", self.yaw_rad) * self.resting.rotation
        return self.rotation * level.inv()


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


def _target_points(state: TowerState, count: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 2) points of the top patch to consider as targets, Chebyshev centre first."""
    polygon = state.top.polygon_xy
    centre, _ = chebyshev_centre(polygon)
    points = [centre, polygon.mean(axis=0)]
    if count and len(polygon) >= 3:
        low, high = polygon.min(axis=0), polygon.max(axis=0)
        tries = rng.uniform(low, high, size=(count * 4, 2))
        inside = [p for p in tries if signed_margin(p, polygon) > 0][:count]
        points.extend(inside)
    return np.asarray(points)


def propose(
    state: TowerState,
    remaining: Sequence[ObjectDef],
    resting: Mapping[str, Sequence[RestingPose]],
    *,
    tower_masses_kg: np.ndarray,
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
    resting : mapping of object id to its resting poses
    tower_masses_kg : (n,) float
        Masses of the tower's objects, bottom first.
    params : CandidateParams
    weights : StabilityWeights
    rng : numpy.random.Generator
        Draws the target points and the yaw phases.

    Returns
    -------
    list of Candidate
        The ones worth simulating, ``params.simulated`` at most, best predicted first.
    """
    volumes = {obj.id: obj.volume_m3 for obj in remaining}
    on_ground = state.top is None
    if on_ground:
        targets = np.zeros((1, 2))
        top_tilt = 0.0
        tilts = [(False, Rotation.identity())]
    else:
        targets = _target_points(state, params.target_samples, rng)
        top_tilt = state.top.tilt_rad
        top_margin = np.array([signed_margin(t, state.top.polygon_xy) for t in targets])
        coms = np.array([p.position[:2] for p in state.poses])
        aligned = (True, tilt_to(state.top.normal))
        level = (False, Rotation.identity())
        tilts = {"level": [level], "top": [aligned], "both": [aligned, level]}[params.alignment]

    ranked: list[tuple[float, Candidate]] = []
    for obj in remaining:
        others = [v for k, v in volumes.items() if k != obj.id]
        order = order_share(obj.volume_m3, others)
        if on_ground:
            options = [(targets[0], np.inf, np.inf)]
        else:
            # the best target point for this object's mass: the least predicted margin cost
            # (the new object's margin on the top patch, and the sub-stack margins below);
            # ties (both margins beyond the scale) keep the earliest point, the patch's centre.
            # The patch's centre is proposed too: the prediction treats the top as flat.
            masses = np.append(tower_masses_kg, obj.mass_kg)
            scored = []
            for index, point in enumerate(targets):
                sub = substack_margins(masses, np.vstack([coms, point]), state.interfaces).min(
                    initial=np.inf
                )
                probe = StabilityTerms(top_margin[index], sub, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0)
                scored.append((stability_cost(probe, weights), index, sub))
            best = min(scored, key=lambda item: (item[0], item[1]))
            options = [(targets[best[1]], top_margin[best[1]], best[2])]
            if best[1] != 0 and np.linalg.norm(targets[best[1]] - targets[0]) > 0.005:
                options.append((targets[0], top_margin[0], scored[0][2]))
        for pose in resting[obj.id][: params.poses_per_object]:
            phase = float(rng.uniform(0.0, 2.0 * np.pi))
            for k in range(params.yaws):
                target, target_margin, substack = options[k % len(options)]
                terms = StabilityTerms(
                    margin_m=float(min(pose.base_margin_m, target_margin)),
                    substack_margin_m=float(substack),
                    tilt_rad=float(top_tilt),
                    friction=obj.friction,
                    shift_m=0.0,
                    rock_rad=0.0,
                    top_quality=top_quality(pose.top, weights),
                    order=order,
                )
                cost = stability_cost(terms, weights)
                yaw = phase + 2.0 * np.pi * k / params.yaws
                for aligned_flag, tilt in tilts:
                    ranked.append(
                        (
                            cost,
                            Candidate(
                                object_id=obj.id,
                                resting=pose,
                                yaw_rad=yaw,
                                aligned=aligned_flag,
                                rotation=orientation(pose, yaw, tilt),
                                target_xy=np.array(target, dtype=float),
                                predicted=terms,
                                predicted_cost=cost,
                            ),
                        )
                    )
    ranked.sort(key=lambda item: item[0])
    chosen: list[Candidate] = []
    per_object: dict[str, int] = {}
    for _, candidate in ranked:
        if per_object.get(candidate.object_id, 0) >= params.per_object:
            continue
        chosen.append(candidate)
        per_object[candidate.object_id] = per_object.get(candidate.object_id, 0) + 1
        if len(chosen) >= params.simulated:
            break
    return chosen
