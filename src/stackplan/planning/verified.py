"""The ``verified`` planner: the paper's candidate search, with the judge in the loop.

The paper's greedy search (:mod:`~stackplan.planning.paper`) places, at every layer, the one
candidate of least cost, even when the tower it tested against was frozen and the tower as a
robot builds it would fall. This planner keeps the paper's candidate generation and cost, and
changes what counts as valid and what happens when the best candidate is not:

1. **Candidates.** Every remaining object is tried in ``n_samples`` random orientations (the
   paper's samples) and in its ``resting_poses`` most probable resting poses on a plane, each
   at ``resting_yaws`` yaws (:mod:`~stackplan.planning.resting`): a flat face down, so a stone
   with a fracture face can land on it. Each is dropped onto the tower and scored exactly as
   the paper does (:func:`~stackplan.planning.paper.valid_pose`,
   :func:`~stackplan.planning.paper.cost_pose`).
2. **Order.** The valid candidates are ranked by the logarithm of the paper's cost plus
   ``size_weight`` times the share of the remaining objects larger (by volume) than the
   candidate's object (large stones low; 0 is the paper's ranking, a large weight places the
   largest object that has a valid candidate). Only as many objects are evaluated as the
   walk down this ranking needs (``prune``): a candidate's rank is at least
   ``log(beta1 / A) + size``, and its area of support ``A`` is at most the shadow of the
   smaller of it and the top object, so objects are evaluated least bound first, and one
   whose bound is above the rank of the candidate to check next is left out. The plan is the
   one of evaluating every candidate, with about half the drops on slabs.
3. **The whole tower, as a robot builds it.** In that order, up to ``checks`` candidates are
   built into the tower the way ``stackplan verify`` builds a plan (every object dynamic,
   placed one at a time at its planned pose and left to settle, then the hold): the first whose
   tower stands, and with ``noise_trials`` also stands in at least ``min_standing`` of that many
   builds under placement errors (``noise_mm``, ``noise_deg``, drawn from the planner's
   generator), is placed. The noisy builds move on once the tower is at rest
   (``rest_speed_mm_s``) and come first; the nominal build, with verify's full times, only
   for a tower that has passed them.
4. **Depth first.** When no candidate of a layer stands, the layer may draw its candidates
   afresh (``resample`` times, 0 by default); then the placement below is undone and the
   next standing candidate of that layer (another object) is placed instead, at most
   ``backtracks`` times (2 for rocks, 1 for flat stones); the search keeps the tallest tower
   found.
5. **Confirmation.** The tallest tower is built ``confirm_trials`` more times under the same
   noise; while fewer than ``confirm_standing`` of them stand, its top object is dropped (never
   the base; ``confirm_base`` confirms a base when it is checked). When it loses objects, the
   other towers the search placed are confirmed too, tallest first, while one could still be
   taller (``confirm_others``), and the tallest that stands is the plan. With ``retarget`` (and
   without ``confirm_each``, whose towers had it when checked) it must also stand in verify's
   nominal build first. With ``confirm_each`` every checked tower that
   passes its noisy builds is confirmed too, before it is placed, and (``reconfirm``) the
   final tower once more from the ground up, every error drawn afresh.

**Two kinds of stone.** ``stones`` (``"auto"`` by default) sets nine parameters by the shape
of the objects, unless they are given: when at least two thirds of the objects are flat (one
of their three most probable resting poses has a base and a top that each hold a circle of a
third of the cube root of their volume, :func:`~stackplan.planning.resting.flatness`), the
search takes the flat-stones settings, else the rocks' (:data:`STONE_SETTINGS`):

- ``retarget`` (flat stones): a checked tower's targets become the poses its objects rest at
  (found by a build that moves on at rest), and each new candidate is carried along with the
  object it rests on; a tower at those targets that passes its noisy builds is built with
  verify's full times too (the planned poses if it falls there), and so is the final tower
  (its top objects dropped until it stands), not every checked tower. The search tests
  candidates on the tower as planned (coarse convex parts, frozen) and places them on the
  tower as it stands (fine parts, settled), which is lower by millimetres that add up with
  height; on slabs that is what ends the rocks' settings' towers.
- ``size_weight`` 3 (flat stones; 0 for rocks): large stones low.
- ``backtracks`` 1 (flat stones; 2 for rocks): on slabs a dead end is seldom undone for
  long, on rocks the second undone buys a taller tower (with ``confirm_others``, the towers
  of two that a dead end leaves behind are the ones the confirmation falls back on).
- ``offset_radius`` 0 (flat stones; 0.5 for rocks): a slab's flat top is over its centre, a
  broken rock's flat spot seldom is.
- ``level`` ``"yaw"`` (flat stones; ``"off"`` for rocks): a resting pose's first yaw on a
  tower is the one that leaves the most nearly level top, so the tapers of the slabs do not
  add up.
- ``confirm_each`` (flat stones): a tower is confirmed when it is checked, so the search
  goes on where the confirmation would only have cut the tower down; the final tower is
  confirmed once more from the ground up (``reconfirm``), because with ``chain_builds`` the
  checks' builds share the lower tower's errors.
- ``chain_builds`` (flat stones): a check's builds, but verify's nominal one, place the new
  object on kept builds of the tower placed so far
  (:class:`~stackplan.planning.chains.TowerChains`), not the whole tower from the ground up.
- ``noise_mm``, ``noise_deg`` 3 (flat stones; 2.5 for rocks): the checks' placement errors.
  Kept builds draw the lower tower's errors once per chain, not once per check, so a tower
  passes on fewer independent draws; the wider margin pays for that.

Each kind's settings lose on the other kind (``docs/planners.md``, "Flat stones").

The nominal check is verify's own nominal build (of the plan so far; with ``retarget``, of
each tower that would be placed and of the final plan), so a plan of this planner stands in
``stackplan verify`` by construction (same objects, same simulation); the noise check and the
confirmation make it stand under placement errors too, at the price of the fragile placements
a frozen tower accepts.
``docs/planners.md`` has the measurements.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams
from stackplan.planning.base import (
    LayerRecord,
    Placement,
    PlanResult,
    ProgressCallback,
    ProgressEvent,
    Status,
)
from stackplan.planning.chains import TowerChains
from stackplan.planning.paper import PaperParams, Trial, sample_orientation, trial_placement
from stackplan.planning.parallel import ObjectEvaluator, ObjectTask, make_evaluator
from stackplan.planning.registry import PlannerFactory, register_planner
from stackplan.planning.resting import (
    RestingParams,
    RestingPose,
    flatness,
    resting_poses,
    top_patch,
)
from stackplan.planning.stability import StabilityWeights, order_share, top_quality
from stackplan.planning.stack import Level

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CheckParams:
    """What the ``verified`` planner adds to the paper's parameters.

    Attributes
    ----------
    resting_poses : int
        Most probable resting poses per object tried at every layer, besides the random
        samples (0: the paper's random orientations only).
    resting_yaws : int
        Yaws per resting pose (evenly spaced from a random phase).
    stones : str
        ``"rocks"``, ``"flat"`` or ``"auto"`` (the default): which of :data:`STONE_SETTINGS`
        the parameters left at ``None`` (``size_weight``, ``backtracks``, ``offset_radius``,
        ``retarget``, ``level``, ``confirm_each``, ``chain_builds``, ``noise_mm``,
        ``noise_deg``) take.
        ``"auto"`` picks ``"flat"`` when at least :data:`FLAT_SHARE` of the objects to plan
        are flat (:func:`~stackplan.planning.resting.flatness` at least :data:`FLAT_STONE`),
        else ``"rocks"``; the plan file records the choice (``extra.stones``: ``kind``, and
        under ``set`` the values the unset parameters took).
    size_weight : float or None
        Weight of the large-stones-low term added to the paper's cost when ranking (``None``:
        by ``stones``).
    top_weight : float
        Weight of ``1 - q`` in the ranking, ``q`` in [0, 1] the quality of the top the
        candidate leaves for the next object (the radius of the largest circle inside its
        flattest, widest top patch over 3 cm, times ``1 - tilt / 10 degrees``).
    checks : int
        Candidates at most built into the whole tower per layer, best ranked first.
    noise_trials : int
        Noisy builds of the tower per checked candidate (0: the nominal build only).
    noise_mm, noise_deg : float or None
        Placement errors of the noisy builds, as ``stackplan verify --noise-mm --noise-deg``;
        ``None``: by ``stones``, 2.5 mm and 2.5 degrees for rocks, 3 and 3 for flat stones, a
        quarter and a half above the 2 mm / 2 degrees the benchmark verifies with: a
        candidate picked because it passed a few noisy builds has passed them partly by luck,
        and the margin pays for that (on slabs, whose kept builds draw the lower tower's
        errors once per chain, a quarter was not enough).
    min_standing : float
        Share of the noisy builds that must stand.
    settle_s, hold_s : float
        Verify's settling time after each object and hold after the last, seconds.
    offset_radius : float or None
        Each resting-pose drop on a tower goes to a random point within this share of the
        radius of the largest circle inside the top's polygon of support, around the paper's
        drop point (its centroid), not always to the centroid: the flat spot of a broken
        rock's top is seldom over the centre of its footprint (``None``: by ``stones``).
    backtracks : int or None
        When no candidate of a layer stands, the placement below is undone and the next
        standing candidate of that layer (another object) placed instead, at most this many
        times per search; the tallest tower found is the plan. 0 is a greedy search
        (``None``: by ``stones``, 2 for rocks and 1 for flat stones).
    resample : int
        When no candidate of a layer stands, the layer draws a fresh set of candidates (new
        random orientations, yaws and drop points, ``checks`` more towers) up to this many
        times before the placement below is undone (0: never). A top on which few candidates
        stay is where a tower ends, and drawing there again is cheaper than undoing a layer.
    rest_speed_mm_s : float
        A noisy build ends each settling time, and the hold, once every object has been slower
        than this for a quarter of a second (0: verify's full times). The nominal build always
        runs verify's full times, so a plan still stands in verify by construction.
    confirm_trials, confirm_standing : int, float
        The tallest tower found is built ``confirm_trials`` more times under the same noise;
        while fewer than ``confirm_standing`` of them stand, its top object is dropped (0: no
        confirmation). A few noisy builds per layer let a fragile tower through by luck.
    confirm_base : bool
        The confirmation never drops the last object, so a plan may be a single fragile stone.
        With this, a base candidate must also stand in ``confirm_standing`` of
        ``confirm_trials`` noisy builds when it is checked (cheap: one object), or the next
        candidate is tried. Off by default: on the benchmark's rocks it made every plan robust
        but stacked fewer stones on 10 (``docs/planners.md``).
    confirm_others : bool
        When the tallest tower found loses objects in the confirmation, the other towers the
        search placed are confirmed too, tallest first (the first found of equals), while one
        of them could still be taller than the best confirmed so far; the tallest confirmed is
        the plan. Without it a search whose one tower of two fails the confirmation ends with
        a single stone, though it may have placed other towers of two that stand. On by
        default; it costs nothing where the confirmation cuts nothing.
    confirm_upto : int
        A checked tower of at most this many objects (but one) that passes its noisy builds is
        confirmed before it is placed, as ``confirm_each`` confirms every one (0: none); the
        final tower is still confirmed at the end. With the confirmation only at the end, a
        search whose one tower of two fails it ends with a single stone, where another
        candidate on that base might have stood. Off by default: on the benchmark's rocks it
        stacked about as many, and the towers of two it saved were the fragile ones
        (``docs/planners.md``).
    prune : bool
        Evaluate a layer's objects as the walk down the ranking needs them, those whose
        candidates might rank best first, and leave out those whose candidates cannot rank
        among the ones checked (:meth:`VerifiedSearch.rank_bounds`): the same plan, with less
        physics. False evaluates every candidate of every layer.
    retarget : bool or None
        A checked tower's targets become the poses its objects rest at when it is built (a
        nominal build that moves on at rest), and each candidate is placed on the object below
        where that object rests, at the pose the frozen-tower drop gave it relative to that
        object; a tower that passes its noisy builds is built at those with verify's full
        times (at the planned poses if it falls there), and so is the final tower, its top
        dropped until it stands. False keeps the frozen-tower poses and builds every checked
        tower with verify's full times. ``None``: by ``stones``.
    confirm_each : bool or None
        A checked tower that passes its ``noise_trials`` builds is built under noise until it
        has had ``confirm_trials`` (those passed count) before it is placed, and must stand in
        ``confirm_standing`` of them, or the next candidate is checked; the final tower then
        needs no confirmation but ``reconfirm``'s. The search goes on from a tower the
        confirmation would have cut down, at the price of ``confirm_trials - noise_trials``
        more builds of every tower that passes its noisy builds. ``None``: by ``stones``.
    reconfirm : bool
        With ``confirm_each``, the final tower is still confirmed as a tower is without it:
        built ``confirm_trials`` more times under noise from the ground up, its top dropped
        while fewer than ``confirm_standing`` of them stand. With ``chain_builds`` the
        confirmations at each check stand on the kept builds' noisy instances of the lower
        tower, drawn once per chain; these builds draw every object's errors afresh. On by
        default; it does nothing without ``confirm_each`` (the rocks' setting).
    level : str or None
        ``"yaw"``: on a tower, the first yaw of every resting pose is the one that leaves the
        most nearly level top (:func:`leveling_yaw`; the others evenly spaced from it), where
        both the top below and the pose have a top patch; ``"off"``: a random phase.
        ``None``: by ``stones``.
    chain_builds : bool or None
        Every build of a check but verify's nominal one (with full times, still from the
        ground up) continues a kept build of the tower placed so far, so it places the new
        object only, not the whole tower (:class:`~stackplan.planning.chains.TowerChains`):
        the noisy builds stand on the same noisy instances of the lower tower for every
        candidate and every layer above (a chain whose build fell is built again with new
        errors), and re-targeting moves the new top's target only. ``None``: by ``stones``.
    """

    stones: str = field(
        default="auto",
        metadata={"help": "'rocks', 'flat' or 'auto': the settings of the parameters left unset"},
    )
    resting_poses: int = field(default=4, metadata={"help": "resting poses tried per object"})
    resting_yaws: int = field(default=2, metadata={"help": "yaws per resting pose"})
    size_weight: float | None = field(
        default=None,
        metadata={"help": "weight of the large-stones-low term in the ranking (unset: stones)"},
    )
    top_weight: float = field(
        default=0.0, metadata={"help": "weight of the new top's quality in the ranking"}
    )
    checks: int = field(default=4, metadata={"help": "candidates built into the tower per layer"})
    noise_trials: int = field(default=4, metadata={"help": "noisy builds per checked candidate"})
    noise_mm: float | None = field(
        default=None, metadata={"help": "std of the x, y placement error (unset: stones)"}
    )
    noise_deg: float | None = field(
        default=None, metadata={"help": "std of the rotation error (unset: stones)"}
    )
    min_standing: float = field(
        default=1.0, metadata={"help": "share of the noisy builds that must stand"}
    )
    settle_s: float = field(default=1.0, metadata={"help": "settling time after each object"})
    hold_s: float = field(default=3.0, metadata={"help": "hold after the last object"})
    offset_radius: float | None = field(
        default=None,
        metadata={"help": "resting drops spread over this share of the top's inner radius"},
    )
    backtracks: int | None = field(
        default=None,
        metadata={"help": "dead ends undone, trying the layer below again (unset: stones)"},
    )
    resample: int = field(
        default=0,
        metadata={"help": "fresh draws of a layer's candidates when none of them stands"},
    )
    rest_speed_mm_s: float = field(
        default=1.0,
        metadata={"help": "noisy builds move on once everything is slower than this (0: never)"},
    )
    confirm_trials: int = field(
        default=10, metadata={"help": "noisy builds of the final tower (0: none)"}
    )
    confirm_standing: float = field(
        default=0.9, metadata={"help": "share of them that must stand, or its top is dropped"}
    )
    confirm_base: bool = field(
        default=False, metadata={"help": "a base is confirmed when it is checked"}
    )
    confirm_others: bool = field(
        default=True,
        metadata={"help": "the other towers found are confirmed when the tallest is cut down"},
    )
    confirm_upto: int = field(
        default=0,
        metadata={"help": "towers of at most this many objects confirmed when checked"},
    )
    retarget: bool | None = field(
        default=None, metadata={"help": "targets become the poses the built tower rests at"}
    )
    prune: bool = field(
        default=True,
        metadata={"help": "leave out objects whose candidates cannot rank among those checked"},
    )
    confirm_each: bool | None = field(
        default=None,
        metadata={"help": "a checked tower is confirmed before it is placed (unset: stones)"},
    )
    reconfirm: bool = field(
        default=True,
        metadata={"help": "with confirm_each, the final tower is confirmed again from the ground"},
    )
    level: str | None = field(
        default=None,
        metadata={"help": "'off' or 'yaw': resting poses turned to level the top (unset: stones)"},
    )
    chain_builds: bool | None = field(
        default=None,
        metadata={"help": "checks place the new object on kept builds (unset: stones)"},
    )

    def __post_init__(self) -> None:
        paramcheck.integers(
            self,
            (
                "resting_poses",
                "resting_yaws",
                "noise_trials",
                "resample",
                "confirm_trials",
                "confirm_upto",
            ),
            minimum=0,
        )
        paramcheck.integers(self, ("checks",), minimum=1)
        paramcheck.integers(self, ("backtracks",), minimum=0, optional=True)
        if self.resting_poses and not self.resting_yaws:
            raise ParameterError("resting_yaws must be at least 1 when resting_poses is")
        paramcheck.one_of(self, "stones", ("auto", *STONE_SETTINGS))
        if self.level is not None:
            paramcheck.one_of(self, "level", ("off", "yaw"))
        paramcheck.numbers(
            self, ("size_weight", "offset_radius", "noise_mm", "noise_deg"), optional=True
        )
        paramcheck.numbers(self, ("top_weight", "rest_speed_mm_s"))
        paramcheck.numbers(self, ("settle_s", "hold_s"), strict=True)
        paramcheck.numbers(self, ("min_standing", "confirm_standing"), maximum=1.0)
        paramcheck.flags(self, ("confirm_base", "confirm_others", "prune", "reconfirm"))
        paramcheck.flags(self, ("retarget", "confirm_each", "chain_builds"), optional=True)
        paramcheck.typed(self)

    def stone_values(self, kind: str) -> dict[str, Any]:
        """The values :data:`STONE_SETTINGS` gives, for ``kind`` (``"rocks"`` or ``"flat"``),
        to the parameters left at ``None``."""
        return {k: v for k, v in STONE_SETTINGS[kind].items() if getattr(self, k) is None}

    def confirmed_when_checked(self, objects: int) -> bool:
        """Is a checked tower of ``objects`` objects that passes its noisy builds confirmed
        before it is placed (``confirm_each``, ``confirm_upto``; never a single object)?"""
        return objects > 1 and (bool(self.confirm_each) or objects <= self.confirm_upto)

    def for_stones(self, kind: str) -> CheckParams:
        """These parameters with those left at ``None`` set as :data:`STONE_SETTINGS` has
        them for ``kind`` (:meth:`stone_values`)."""
        return dataclasses.replace(self, **self.stone_values(kind))


#: What ``stones`` sets, for the parameters left unset. Rocks: the paper's ranking, drops
#: spread over the top, where a broken rock's flat spot seldom sits over its centre, and two
#: dead ends undone. Flat stones: the targets where the built tower rests, large stones low,
#: every drop over the centre of the top, each slab turned to level the top, each tower
#: confirmed before it is placed, checks that build on kept builds of the tower, a wider
#: margin of placement errors in the checks (kept builds draw the lower tower's errors once),
#: and one dead end undone. The measurements are in
#: ``docs/planners.md``, "Flat stones".
STONE_SETTINGS: dict[str, dict[str, Any]] = {
    "rocks": {
        "size_weight": 0.0,
        "backtracks": 2,
        "offset_radius": 0.5,
        "retarget": False,
        "level": "off",
        "confirm_each": False,
        "chain_builds": False,
        "noise_mm": 2.5,
        "noise_deg": 2.5,
    },
    "flat": {
        "size_weight": 3.0,
        "backtracks": 1,
        "offset_radius": 0.0,
        "retarget": True,
        "level": "yaw",
        "confirm_each": True,
        "chain_builds": True,
        "noise_mm": 3.0,
        "noise_deg": 3.0,
    },
}
#: A candidate's area of support is taken to be at most this times half the surface of the
#: convex hull of the candidate and of the top object (see :meth:`VerifiedSearch.rank_bounds`;
#: on the benchmark's slabs and rocks the largest seen is a third of it).
AREA_HEADROOM = 1.2
#: An object is flat when its :func:`~stackplan.planning.resting.flatness` is at least this
#: (the benchmark's slabs score 0.36 and more, three in four of its rocks 0.28 and less) ...
FLAT_STONE = 1.0 / 3.0
#: ... and ``stones="auto"`` takes a set for flat stones when at least this share of it is.
FLAT_SHARE = 2.0 / 3.0


def choose_stones(
    objects: Sequence[ObjectDef],
    check: CheckParams,
    poses: Mapping[str, Sequence[RestingPose]],
) -> tuple[str, dict[str, Any]]:
    """Which settings of :data:`STONE_SETTINGS` a search of ``objects`` takes, and a record of
    why (for the plan file): ``check.stones``, or with ``"auto"`` the flat share of the set."""
    if check.stones != "auto":
        return check.stones, {"stones": check.stones, "kind": check.stones}
    scores = {obj.id: flatness(poses[obj.id], obj.volume_m3) for obj in objects}
    flat = sorted(k for k, v in scores.items() if v >= FLAT_STONE)
    kind = "flat" if objects and len(flat) >= FLAT_SHARE * len(objects) else "rocks"
    record = {
        "stones": "auto",
        "kind": kind,
        "flat_objects": flat,
        "flatness": {k: round(v, 4) for k, v in scores.items()},
    }
    return kind, record


def half_hull_area(obj: ObjectDef) -> float:
    """Half the surface area of ``obj``'s convex hull, m^2: the most its shadow covers (the
    pruning bound's area, :meth:`VerifiedSearch.rank_bounds`, before ``AREA_HEADROOM``)."""
    return 0.5 * float(obj.load_mesh().convex_hull.area)


@dataclass(frozen=True)
class _Ranked:
    rank: float
    order: tuple[int, int]  # (object, sample): the loop's order, for ties
    index: int  # into the remaining objects
    trial: Trial


@dataclass
class _Frame:
    """One layer's candidates on one partial tower: drawn for every remaining object,
    evaluated object by object as the walk down the ranking needs them, and how far they were
    checked.

    ``bounds[j]`` is a lower bound on the rank of every candidate of object ``j``
    (:meth:`VerifiedSearch.rank_bounds`); ``results[j]`` is ``None`` until object ``j`` is
    evaluated. ``ranked`` holds the valid candidates of the evaluated objects, best first: its
    first ``k`` entries are the whole search's first ``k`` once the ``k``-th ranks below the
    bound of every object not evaluated yet.
    """

    remaining: list[ObjectDef]
    tasks: list[ObjectTask]
    sizes: list[float]  # per object, the large-stones-low term of its ranks
    bounds: list[float]
    results: list[list[Trial] | None]
    ranked: list[_Ranked] = field(default_factory=list)
    outcomes: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    evaluated: int = 0  # candidates evaluated so far
    position: int = 0  # next candidate in ``ranked`` to look at
    checked: int = 0  # towers built so far
    dead_ends: set[str] = field(default_factory=set)  # objects placed here that led nowhere
    draw: int = 0  # how many fresh draws of the layer's candidates came before this one

    @property
    def candidates(self) -> int:
        """Candidates drawn, evaluated or not."""
        return sum(len(t.rotations) for t in self.tasks)

    def pending(self) -> list[int]:
        """The objects not evaluated yet, least bound first (ties: loop order)."""
        return sorted(
            (j for j, r in enumerate(self.results) if r is None), key=lambda j: (self.bounds[j], j)
        )

    def known(self, position: int) -> bool:
        """Is ``ranked[position]`` the search's candidate at ``position`` whatever the objects
        not evaluated yet hold (or is nothing left to evaluate)?"""
        pending = self.pending()
        if not pending:
            return True
        return position < len(self.ranked) and self.ranked[position].rank < self.bounds[pending[0]]


def object_poses(
    objects: Sequence[ObjectDef], resting: RestingParams | None = None
) -> dict[str, tuple[RestingPose, ...]]:
    """Every object's resting poses on a plane, most probable first, by object id."""
    params = resting or RestingParams()
    return {obj.id: resting_poses(obj.load_mesh(), params=params, name=obj.id) for obj in objects}


def resting_rotations(poses: Sequence[RestingPose], params: CheckParams) -> list[Rotation]:
    """The ``params.resting_poses`` most probable of an object's resting ``poses`` as
    orientations (object frame to world), yaw not yet applied."""
    return [Rotation.from_quat(p.rotation_xyzw) for p in poses[: params.resting_poses]]


def retargeted(tower: Sequence[Placement], poses: Sequence[Pose]) -> tuple[Placement, ...]:
    """``tower`` with each target moved to the given pose (where the object rests in the
    built tower); how far each moved is kept in its ``extra`` (``retarget_mm``, summed over
    re-targetings)."""
    moved = []
    for placement, pose in zip(tower, poses, strict=True):
        shift = float(np.linalg.norm(pose.position - placement.pose.position)) * 1000.0
        extra = {**placement.extra, "retarget_mm": placement.extra.get("retarget_mm", 0.0) + shift}
        moved.append(dataclasses.replace(placement, pose=pose, extra=extra))
    return tuple(moved)


def on_target(pose: Pose, planned: Pose, target: Pose) -> Pose:
    """``pose`` (planned on an object at ``planned``) carried along to where that object's
    target is, ``target``: the same pose relative to the object it rests on."""
    return Pose.from_matrix(target.matrix() @ np.linalg.inv(planned.matrix()) @ pose.matrix())


def _allowed_falls(trials: int, share: float) -> int:
    """How many of ``trials`` builds may fall when ``share`` of them must stand."""
    return math.floor(trials * (1.0 - share) + 1e-9)


def leveling_yaw(
    below: np.ndarray, above: np.ndarray, *, steps: int = 72, min_gain_deg: float = 0.5
) -> float | None:
    """The yaw (radians, of ``steps`` evenly spaced) that leaves the most nearly level top, or
    ``None`` where no yaw levels it ``min_gain_deg`` more than another.

    An object in a resting pose (base down, its top's upward normal ``above``) that comes to
    rest flat on a top of upward normal ``below`` is tilted by the rotation that takes the
    vertical to ``below``; its new top's normal is then that tilt of the yawed ``above``. A
    slab's two faces are seldom parallel, and at random yaws their tapers add up layer by
    layer; turned against the tilt below, each slab takes it out. On a level top (or with a
    top parallel to the base) the yaw makes no difference.
    """
    tilt = Rotation.align_vectors([below], [[0.0, 0.0, 1.0]])[0]
    yaws = np.linspace(0.0, 2.0 * np.pi, steps, endpoint=False)
    tops = tilt.apply(Rotation.from_euler("z", yaws[:, None]).apply(above))
    tilts = np.degrees(np.arccos(np.clip(tops[:, 2], -1.0, 1.0)))
    if tilts.max() - tilts.min() < min_gain_deg:
        return None
    return float(yaws[int(np.argmin(tilts))])


class VerifiedSearch:
    """One search of the ``verified`` planner (see the module docstring), with ``check`` set
    for one kind of stone (:meth:`CheckParams.for_stones`) and the objects' resting ``poses``
    (:func:`object_poses`)."""

    def __init__(
        self,
        objects: Sequence[ObjectDef],
        *,
        paper: PaperParams,
        check: CheckParams,
        simulation: SimParams,
        rng: np.random.Generator,
        evaluator: ObjectEvaluator,
        poses: Mapping[str, Sequence[RestingPose]],
        progress: ProgressCallback | None = None,
    ) -> None:
        from stackplan.verify import VerifyParams

        if check.stone_values("rocks"):  # a parameter that stones sets is still unset
            raise ParameterError("a search needs check parameters set for a kind of stone")
        self.objects = list(objects)
        self.paper, self.check, self.simulation = paper, check, simulation
        self.rng, self.evaluator, self.progress = rng, evaluator, progress
        self.resting = {obj.id: resting_rotations(poses[obj.id], check) for obj in objects}
        self.hulls: dict[str, np.ndarray] = {}
        self.resting_tops: dict[str, list[np.ndarray | None]] = {}
        self.half_areas: dict[str, float] = {}
        self.nominal = VerifyParams(settle_s=check.settle_s, hold_s=check.hold_s)
        self.noisy = dataclasses.replace(
            self.nominal,
            noise_mm=check.noise_mm,
            noise_deg=check.noise_deg,
            trials=max(1, check.noise_trials),
        )
        self.chains: TowerChains | None = None
        if check.chain_builds:
            self.chains = TowerChains(
                nominal=self.nominal,
                noisy=self.noisy,
                simulation=simulation,
                rest_speed_mm_s=check.rest_speed_mm_s,
                # towers of two are the first confirmed when checked, if any are
                slots=max(
                    check.noise_trials,
                    check.confirm_trials if check.confirmed_when_checked(2) else 0,
                ),
                rng=rng,
            )

    def task(self, levels: Sequence[Level], obj: ObjectDef) -> ObjectTask:
        """The candidates of ``obj`` on ``levels`` at one layer: random samples dropped at
        the paper's point, then resting poses at evenly spaced yaws, each dropped at a random
        point near it (on a tower)."""
        drawn = [
            sample_orientation(self.rng, self.paper.orientation)
            for _ in range(self.paper.n_samples)
        ]
        offsets = [(0.0, 0.0)] * len(drawn)
        yaws = self.check.resting_yaws
        below = self.top_normal(levels[-1].obj, levels[-1].pose.rotation) if levels else None
        for k_rest, rest in enumerate(self.resting[obj.id]):
            phase = float(self.rng.uniform(0.0, 2.0 * np.pi))
            if below is not None and self.check.level == "yaw":
                above = self.resting_top(obj, k_rest)
                level = None if above is None else leveling_yaw(below, above)
                if level is not None:
                    phase = level
            for k in range(yaws):
                turn = Rotation.from_euler("z", phase + 2.0 * np.pi * k / yaws)
                drawn.append(turn * rest)
                angle = self.rng.uniform(0.0, 2.0 * np.pi)
                reach = self.check.offset_radius * np.sqrt(self.rng.uniform())
                offsets.append((float(reach * np.cos(angle)), float(reach * np.sin(angle))))
        spread = bool(levels) and self.check.offset_radius > 0
        return ObjectTask(tuple(levels), obj, tuple(drawn), tuple(offsets) if spread else None)

    def stands(
        self, placements: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> tuple[Placement, ...] | None:
        """The tower ``placements`` as it is to be placed (re-targeted, with ``retarget``), if
        it stands when built as verify builds it, nominally and (with ``noise_trials``) under
        placement noise; ``None`` if it does not. With ``chain_builds`` the builds but
        verify's nominal one continue the kept builds of the tower placed so far, and only
        the new top is re-targeted."""
        check = self.check
        if self.chains is not None:
            self.chains.begin()
        tower = tuple(placements)
        if check.retarget:
            # where the tower rests (a build that moves on at rest) becomes its targets
            settled = self.rest_poses(tower, objects)
            if settled is None:
                return None
            moved = 1 if self.chains is not None else len(tower)
            planned = tower
            tower = (*tower[:-moved], *retargeted(tower[-moved:], settled[-moved:]))
        allowed = _allowed_falls(check.noise_trials, check.min_standing)
        falls = self.check_falls(tower, objects, check.noise_trials, allowed)
        if falls is None:
            return None
        # verify's own build (full times) after the noisy ones, which most towers that fail a
        # check fail first: once per candidate that would be placed, not once per check
        if not self.full_build_stands(tower, objects):
            if not check.retarget:
                return None
            # the re-targeted tower fell: its planned poses next (without a rest exit, the
            # build that found where it rests was that build already)
            tower = planned
            if check.rest_speed_mm_s and not self.full_build_stands(tower, objects):
                return None
            falls = self.check_falls(tower, objects, check.noise_trials, allowed)
            if falls is None:
                return None
        if len(tower) == 1 and check.confirm_base:
            # the confirmation never drops the base, so it is confirmed here
            if not self.stands_noisy(tower, objects, check.confirm_trials, check.confirm_standing):
                return None
        elif check.confirmed_when_checked(len(tower)) and check.confirm_trials:
            # the confirmation now, the builds just made counting towards its trials
            trials, share = check.confirm_trials, check.confirm_standing
            more = trials - check.noise_trials
            allowed = _allowed_falls(trials, share) - falls
            if allowed < 0:
                return None
            if self.check_falls(tower, objects, more, allowed, first=check.noise_trials) is None:
                return None
        return tower

    def rest_poses(
        self, tower: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> tuple[Pose, ...] | None:
        """Where every object of ``tower`` rests in a nominal build that moves on at rest
        (continued on the kept nominal build, with ``chain_builds``), or ``None`` when it
        does not stand."""
        from stackplan.verify import settled_poses

        if self.chains is not None:
            return self.chains.settled(tower, objects)
        return settled_poses(
            tower,
            objects,
            self.nominal,
            self.simulation,
            rest_speed_mm_s=self.check.rest_speed_mm_s,
        )

    def check_falls(
        self,
        tower: Sequence[Placement],
        objects: Sequence[ObjectDef],
        trials: int,
        allowed: int,
        *,
        first: int = 0,
    ) -> int | None:
        """A check's noisy builds of ``tower``: in how many of ``trials`` it falls, or
        ``None`` as soon as that is more than ``allowed`` (:meth:`noisy_falls`; with
        ``chain_builds``, on the kept noisy builds ``first`` to ``first + trials``)."""
        if self.chains is not None:
            return self.chains.noisy_falls(
                tower, objects, trials=trials, allowed=allowed, first=first
            )
        return self.noisy_falls(tower, objects, trials, allowed=allowed)

    def full_build_stands(
        self, placements: Sequence[Placement], objects: Sequence[ObjectDef]
    ) -> bool:
        """Does the tower stand in verify's own nominal build (full times)?"""
        from stackplan.verify import settled_poses

        return settled_poses(placements, objects, self.nominal, self.simulation) is not None

    def stands_noisy(
        self,
        placements: Sequence[Placement],
        objects: Sequence[ObjectDef],
        trials: int,
        share: float,
    ) -> bool:
        """Does the tower stand in at least ``share`` of ``trials`` noisy builds (each from
        its own child of the planner's generator)? Stops once the answer is no."""
        return self.noisy_falls(placements, objects, trials, share) is not None

    def noisy_falls(
        self,
        placements: Sequence[Placement],
        objects: Sequence[ObjectDef],
        trials: int,
        share: float = 1.0,
        *,
        allowed: int | None = None,
    ) -> int | None:
        """In how many of ``trials`` noisy builds the tower falls, or ``None`` as soon as that
        is more than ``allowed`` (by default, as many as ``share`` standing leaves)."""
        from stackplan.verify import build_stands, count_falls, placement_errors

        if allowed is None:
            allowed = _allowed_falls(trials, share)
        if trials <= 0:
            return 0
        builds = (
            build_stands(
                placements,
                objects,
                self.noisy,
                self.simulation,
                errors=placement_errors(len(placements), self.noisy, child),
                rest_speed_mm_s=self.check.rest_speed_mm_s,
            )
            for child in self.rng.spawn(trials)
        )
        return count_falls(builds, allowed)

    def new_frame(self, levels: Sequence[Level], remaining: Sequence[ObjectDef]) -> _Frame:
        """One layer's candidates on ``levels``, drawn for every remaining object (in the
        loop's order, so the draws do not depend on which objects are evaluated), none
        evaluated yet."""
        tasks = [self.task(levels, obj) for obj in remaining]
        volumes = [obj.volume_m3 for obj in remaining]
        sizes = [
            self.check.size_weight * order_share(v, volumes[:j] + volumes[j + 1 :])
            for j, v in enumerate(volumes)
        ]
        return _Frame(
            remaining=list(remaining),
            tasks=tasks,
            sizes=sizes,
            bounds=self.rank_bounds(levels, remaining, sizes),
            results=[None] * len(remaining),
        )

    def rank_bounds(
        self, levels: Sequence[Level], remaining: Sequence[ObjectDef], sizes: Sequence[float]
    ) -> list[float]:
        """Per remaining object, a rank that none of its candidates on ``levels`` can beat
        (``-inf`` for all without ``prune``).

        A candidate's rank is ``log(beta1 / A + beta2 * E) + size (+ top term)``, the top
        term and ``E`` never negative, so it is at least ``log(beta1 / A) + size``. The
        support's area ``A`` is the area of the convex hull of contact points on the top of
        the tower, projected to x-y: at most the shadow of the top object, and (the points
        being within the contact distance of it) about at most the candidate's. The shadow of
        a convex body is at most half its surface; :data:`AREA_HEADROOM` covers convex parts
        that stand a little outside the mesh's hull and the contact distance.
        """
        if not self.check.prune:
            return [-math.inf] * len(remaining)
        top = levels[-1].obj if levels else None
        bounds = []
        for obj, size in zip(remaining, sizes, strict=True):
            shadow = (
                self.half_area(obj)
                if top is None
                else min(self.half_area(obj), self.half_area(top))
            )
            bounds.append(math.log(self.paper.beta1 / (AREA_HEADROOM * shadow)) + size)
        return bounds

    def half_area(self, obj: ObjectDef) -> float:
        """:func:`half_hull_area` of ``obj``, computed once per object."""
        if obj.id not in self.half_areas:
            self.half_areas[obj.id] = half_hull_area(obj)
        return self.half_areas[obj.id]

    def expand(self, frame: _Frame, position: int, layer: int) -> None:
        """Evaluate the frame's objects, least bound first (``workers`` at a time), until
        ``frame.ranked[position]`` is the search's candidate there or every object is
        evaluated (one layer's physics, as much of it as the walk needs)."""
        total = frame.candidates

        def report(tried: int) -> None:
            if self.progress is not None:
                self.progress(
                    ProgressEvent(
                        layer=layer,
                        candidates_tried=tried,
                        candidates_total=total,
                        best_cost=None,
                        placed=layer,
                    )
                )

        def on_trial(_index: int, _trial: Trial) -> None:
            frame.evaluated += 1
            report(frame.evaluated)

        while not frame.known(position):
            began = time.perf_counter()
            batch = frame.pending()[: max(1, self.evaluator.workers)]
            results = self.evaluator.evaluate([frame.tasks[j] for j in batch], on_trial=on_trial)
            for j, trials in zip(batch, results, strict=True):
                frame.results[j] = list(trials)
                self.add_ranked(frame, j)
            frame.ranked.sort(key=lambda r: (r.rank, r.order))
            frame.seconds += time.perf_counter() - began
        report(total)  # the objects left out are done with too

    def add_ranked(self, frame: _Frame, index: int) -> None:
        """Count object ``index``'s evaluated candidates in the frame's outcomes and add the
        valid ones of finite cost to its ranking (unsorted)."""
        obj, trials = frame.remaining[index], frame.results[index] or []
        for trial in trials:
            kind = "random" if trial.sample < self.paper.n_samples else "resting"
            key = f"{kind}: {trial.validity.reason}"
            frame.outcomes[key] = frame.outcomes.get(key, 0) + 1
            if not (trial.validity and trial.cost is not None and math.isfinite(trial.cost.cost)):
                continue
            rank = math.log(max(trial.cost.cost, 1e-300)) + frame.sizes[index]
            if self.check.top_weight:
                rank += self.check.top_weight * (
                    1.0 - self.top_quality(obj, trial.cost.pose.rotation)
                )
            if rank < frame.bounds[index]:
                # the bound's headroom was too small: the pruning may have changed the plan
                log.warning(
                    "a candidate of %s ranks below its bound (%.4g < %.4g)",
                    obj.id,
                    rank,
                    frame.bounds[index],
                )
                frame.outcomes["below bound"] = frame.outcomes.get("below bound", 0) + 1
            frame.ranked.append(_Ranked(rank, (index, trial.sample), index, trial))

    def next_standing(
        self,
        frame: _Frame,
        placements: Sequence[Placement],
        placed: Sequence[ObjectDef],
        levels: Sequence[Level],
    ) -> tuple[_Ranked, tuple[Placement, ...]] | None:
        """The frame's next candidate (in rank order, within its ``checks``) whose tower
        stands, and that tower's plan steps (see :meth:`stands`); objects that led to a dead
        end from this frame are skipped."""
        layer = len(placements)
        while frame.checked < self.check.checks:
            self.expand(frame, frame.position, layer)
            if frame.position >= len(frame.ranked):
                break
            item = frame.ranked[frame.position]
            frame.position += 1
            obj = frame.remaining[item.index]
            if obj.id in frame.dead_ends:
                continue
            frame.checked += 1
            placement = trial_placement(obj, item.trial, layer)
            extra = {**placement.extra, "rank": item.rank, "checked": frame.checked}
            pose = placement.pose
            if placements and self.check.retarget:
                # searched on the tower as planned; placed on the tower as it stands
                pose = on_target(pose, levels[-1].pose, placements[-1].pose)
            placement = dataclasses.replace(placement, pose=pose, extra=extra)
            tower = self.stands([*placements, placement], [*placed, obj])
            if tower is not None:
                return item, tower
        return None

    def run(self) -> PlanResult:
        """Depth-first: place the best standing candidate of each layer; when a layer has
        none, undo the layer below and take its next standing candidate instead, at most
        ``backtracks`` times. The answer is the tallest tower found (the first of equals)."""
        chains = self.chains
        try:
            result = self.search()
        finally:
            if chains is not None:
                chains.close()
        if chains is None:
            return result
        record = {"objects_placed": chains.placed, "fallbacks": chains.fallbacks}
        return dataclasses.replace(result, extra={**result.extra, "chain_builds": record})

    def search(self) -> PlanResult:
        """:meth:`run`'s search."""
        start = time.perf_counter()
        placements: list[Placement] = []
        placed: list[ObjectDef] = []
        levels: list[Level] = []
        frames: list[_Frame] = []
        trace: list[LayerRecord] = []
        saved: list[list[Placement]] = []  # the plan before each layer
        towers: list[tuple[Placement, ...]] = []  # every tower placed, in the order found
        best: tuple[Placement, ...] = ()
        backtracks = self.check.backtracks
        limit = self.paper.max_layers
        status = Status.NO_VALID_CANDIDATE
        while True:
            layer = len(placements)
            used = {obj.id for obj in placed}
            remaining = [obj for obj in self.objects if obj.id not in used]
            if not remaining:
                status = Status.ALL_PLACED
                break
            if limit is not None and layer >= limit:
                status = Status.LIMIT_REACHED
                break
            began = time.perf_counter()
            fresh = layer == len(frames)
            if fresh:
                frames.append(self.new_frame(levels, remaining))
            frame = frames[-1]
            checks_before, evaluated_before = frame.checked, frame.evaluated
            seconds_before, outcomes_before = frame.seconds, dict(frame.outcomes)
            found = self.next_standing(frame, placements, placed, levels)
            chosen = None if found is None else found[0]
            trace.append(
                LayerRecord(
                    layer=layer,
                    candidates=frame.evaluated - evaluated_before,
                    valid=len(frame.ranked),
                    best_cost=None if chosen is None else chosen.trial.cost.cost,
                    chosen=None if chosen is None else frame.remaining[chosen.index].id,
                    seconds=time.perf_counter() - began,
                    extra={
                        "revisit": not fresh,
                        "draw": frame.draw,
                        "checked": frame.checked - checks_before,
                        "rank": None if chosen is None else chosen.rank,
                        "outcomes": {
                            k: n - outcomes_before.get(k, 0)
                            for k, n in frame.outcomes.items()
                            if n > outcomes_before.get(k, 0)
                        },
                        "evaluate_seconds": frame.seconds - seconds_before,
                        "pruned": frame.candidates - frame.evaluated,
                    },
                )
            )
            if found is not None:
                chosen, tower = found
                obj = frame.remaining[chosen.index]
                if self.chains is not None:
                    self.chains.commit(tower, [*placed, obj])
                saved.append(placements)
                placements = list(tower)
                placed.append(obj)
                cost = chosen.trial.cost
                levels.append(Level(obj=obj, pose=cost.pose, support=cost.support))
                towers.append(tuple(placements))
                if len(placements) > len(best):
                    best = tuple(placements)
                continue
            # a dead end: nothing stands on this tower
            if frame.draw < self.check.resample:
                # draw the layer's candidates again before undoing the layer below
                again = self.new_frame(levels, remaining)
                again.draw, again.dead_ends = frame.draw + 1, frame.dead_ends
                frames[-1] = again
                continue
            frames.pop()
            if not placements or backtracks <= 0:
                break
            backtracks -= 1
            frames[-1].dead_ends.add(placed[-1].id)
            placements = saved.pop()
            if self.chains is not None:
                self.chains.pop()
            placed.pop()
            levels.pop()
        if status is not Status.NO_VALID_CANDIDATE:
            best = tuple(placements)
        confirmed, dropped = self.confirmed(best)
        others: list[dict[str, Any]] = []
        if self.check.confirm_others and len(confirmed) < len(best):
            confirmed, others = self.confirmed_other(towers, best, confirmed)
        if len(confirmed) < len(best):
            # the top placement did not stand up to the confirmation: it was not valid after all
            status = Status.NO_VALID_CANDIDATE
        return PlanResult(
            placements=confirmed,
            status=status,
            trace=tuple(trace),
            planning_seconds=time.perf_counter() - start,
            extra={
                "confirmation": {
                    "searched": len(best),
                    "dropped": dropped,
                    "others": others,
                }
            },
        )

    def confirmed_other(
        self,
        towers: Sequence[tuple[Placement, ...]],
        best: tuple[Placement, ...],
        confirmed: tuple[Placement, ...],
    ) -> tuple[tuple[Placement, ...], list[dict[str, Any]]]:
        """The tallest of the confirmed ``best`` (the search's tallest tower cut down to
        ``confirmed``) and of the other ``towers`` found, confirmed tallest first while one
        could still be taller (:meth:`confirmed`); and a record of each other tower tried (its
        objects' ids and how many of them stood). A tower of the same objects as one already
        judged (a part of ``best``, or of a tower tried before; with ``retarget`` its targets
        may differ by the re-targetings since) is not built again."""

        def key(tower: Sequence[Placement]) -> tuple[str, ...]:
            return tuple(p.object_id for p in tower)

        judged = {key(best[:k]) for k in range(len(confirmed), len(best) + 1)}
        record: list[dict[str, Any]] = []
        for tower in sorted(towers, key=len, reverse=True):  # stable: the first found first
            if len(tower) <= len(confirmed):
                break
            if key(tower) in judged:
                continue
            kept, _dropped = self.confirmed(tower)
            judged.update(key(tower[:k]) for k in range(len(kept), len(tower) + 1))
            record.append({"objects": [p.object_id for p in tower], "stood": len(kept)})
            if len(kept) > len(confirmed):
                confirmed = kept
        return confirmed, record

    def confirmed(
        self, tower: tuple[Placement, ...]
    ) -> tuple[tuple[Placement, ...], list[dict[str, Any]]]:
        """``tower`` less as many top objects as it takes for the rest to stand in verify's
        nominal build (with ``retarget``, whose searches check re-targeted towers with builds
        that move on at rest, and with full times only the towers that would be placed, whose
        lower objects were re-targeted since) and in ``confirm_standing`` of
        ``confirm_trials`` noisy builds
        (a single object needs no noisy builds), and a record of each object dropped (its id,
        the height of the tower it topped and the build that tower failed)."""
        # with confirm_each every tower placed was confirmed (and with retarget fully built)
        # when it was checked
        if self.check.confirm_each and not self.check.reconfirm:
            return tower, []
        full_build = self.check.retarget and not self.check.confirm_each
        trials = self.check.confirm_trials
        by_id = {obj.id: obj for obj in self.objects}
        dropped: list[dict[str, Any]] = []
        while tower:
            objects = [by_id[p.object_id] for p in tower]
            if full_build and not self.full_build_stands(tower, objects):
                log.info("the tower of %d does not stand in verify's build", len(tower))
                failed = "nominal"
            elif not trials or len(tower) == 1:
                break
            elif self.stands_noisy(tower, objects, trials, self.check.confirm_standing):
                break
            else:
                log.info("the tower of %d does not stand in confirmation", len(tower))
                failed = "noisy"
            dropped.append({"object": tower[-1].object_id, "objects": len(tower), "failed": failed})
            tower = tower[:-1]
        return tower, dropped

    def top_normal(self, obj: ObjectDef, rotation: Rotation) -> np.ndarray | None:
        """The upward normal of ``obj``'s flattest, widest top patch at ``rotation``, or
        ``None`` where it has none level enough (:func:`~stackplan.planning.resting.top_patch`)."""
        patch = top_patch(rotation.apply(self.hull(obj)))
        return None if patch.area_m2 <= 0.0 else np.asarray(patch.normal, dtype=float)

    def resting_top(self, obj: ObjectDef, index: int) -> np.ndarray | None:
        """:meth:`top_normal` of ``obj`` in its ``index``-th resting pose (yaw not applied),
        computed once per pose: every layer draws the same poses."""
        if obj.id not in self.resting_tops:
            self.resting_tops[obj.id] = [self.top_normal(obj, r) for r in self.resting[obj.id]]
        return self.resting_tops[obj.id][index]

    def hull(self, obj: ObjectDef) -> np.ndarray:
        """The vertices of ``obj``'s convex hull, computed once per object."""
        if obj.id not in self.hulls:
            self.hulls[obj.id] = np.asarray(obj.load_mesh().convex_hull.vertices)
        return self.hulls[obj.id]

    def top_quality(self, obj: ObjectDef, rotation: Rotation) -> float:
        """How good a base ``obj`` at ``rotation`` makes for the next object, in [0, 1]: the
        radius of the largest circle inside its flattest, widest top patch over 3 cm, times
        ``1 - tilt / 10 degrees`` (:func:`~stackplan.planning.stability.top_quality`)."""
        return top_quality(top_patch(rotation.apply(self.hull(obj))), StabilityWeights())


class VerifiedPlanner:
    """The ``verified`` planner behind the :class:`~stackplan.planning.base.Planner`
    interface."""

    def __init__(
        self,
        paper: PaperParams | None = None,
        check: CheckParams | None = None,
        *,
        simulation: SimParams | None = None,
        name: str = "verified",
    ) -> None:
        self.name = name
        self.paper = paper or PaperParams()
        self.check = check or CheckParams()
        self.simulation = simulation or SimParams()

    def parameters(self) -> dict[str, Any]:
        return {**self.paper.to_dict(), **asdict(self.check)}

    @property
    def settings(self) -> dict[str, Any]:
        """What the parameters left at ``None`` take, by kind of stone
        (:data:`STONE_SETTINGS`): a sweep's run fingerprints include it, so a changed setting
        is a changed run."""
        return {"stone_settings": STONE_SETTINGS}

    def plan(
        self,
        objects: Sequence[ObjectDef],
        *,
        rng: np.random.Generator,
        progress: ProgressCallback | None = None,
    ) -> PlanResult:
        poses = object_poses(objects) if self.needs_poses else {obj.id: () for obj in objects}
        kind, record = choose_stones(objects, self.check, poses)
        record["set"] = self.check.stone_values(kind)
        log.info("planning for %s stones (stones=%s)", kind, self.check.stones)
        with make_evaluator(self.paper, simulation=self.simulation) as evaluator:
            search = VerifiedSearch(
                objects,
                paper=self.paper,
                check=self.check.for_stones(kind),
                simulation=self.simulation,
                rng=rng,
                evaluator=evaluator,
                poses=poses,
                progress=progress,
            )
            result = search.run()
        return dataclasses.replace(result, extra={**result.extra, "stones": record})

    @property
    def needs_poses(self) -> bool:
        """Whether a search uses the objects' resting poses (as candidates, or to judge
        whether they are flat)."""
        return self.check.resting_poses > 0 or self.check.stones == "auto"


_PAPER_FIELDS = {f.name for f in dataclasses.fields(PaperParams)}
_CHECK_FIELDS = {f.name for f in dataclasses.fields(CheckParams)}


def _factory(name: str, defaults: Mapping[str, Any]) -> PlannerFactory:
    def make(*, simulation: SimParams | None = None, **parameters: Any) -> VerifiedPlanner:
        unknown = set(parameters) - _PAPER_FIELDS - _CHECK_FIELDS
        if unknown:
            raise TypeError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        # the early stop halves the physics of every candidate; its rare wrong verdicts cost
        # nothing here, because the tower check judges whatever would be placed
        values = {"early_stop": True, **defaults, **parameters}
        paper = PaperParams(**{k: v for k, v in values.items() if k in _PAPER_FIELDS})
        check = CheckParams(**{k: v for k, v in values.items() if k in _CHECK_FIELDS})
        return VerifiedPlanner(paper, check, simulation=simulation, name=name)

    return make


#: The registered presets (name -> parameters over the defaults; a user's parameters override
#: them). Measured in docs/planners.md ("How tall any search here gets").
VARIANTS: dict[str, dict[str, Any]] = {
    # the default
    "verified": {},
    # a far wider search: three times the random samples, half again the resting poses and
    # twice their yaws, twice the checks a layer and 16 dead ends; on the benchmark's broken
    # rocks a median of 5 of 10 stones where the default stacks 3.5 (the tallest robust
    # towers measured on them), in six times the time, 8 of 10 plans robust where the
    # default's 10 are; on slabs fewer and less robust than the default
    "verified-thorough": {
        "n_samples": 30,
        "resting_poses": 6,
        "resting_yaws": 4,
        "checks": 8,
        "backtracks": 16,
    },
}

for _name, _defaults in VARIANTS.items():
    register_planner(_name, _factory(_name, _defaults))

#: Every idea of the planner switched off: the paper's candidates and ranking, and the best
#: candidate whose tower stands as verify builds it is placed.
_ALL_OFF: dict[str, Any] = {
    "resting_poses": 0,
    "offset_radius": 0.0,
    "noise_trials": 0,
    "early_stop": False,
    "rest_speed_mm_s": 0.0,
    "backtracks": 0,
    "confirm_trials": 0,
    "confirm_others": False,
    "checks": 8,
}
#: A rung's change that takes the parameter's default.
_DEFAULT = object()

#: After the first rung (every idea off), each rung switches one more idea on (to its default,
#: or to the value given), in this order.
_RUNGS: tuple[tuple[str, str, Any], ...] = (
    ("2-resting", "resting_poses", _DEFAULT),  # + resting poses (a flat face down)
    ("3-offsets", "offset_radius", _DEFAULT),  # + resting drops spread over the top
    ("4-noise", "noise_trials", _DEFAULT),  # + the tower must also stand in noisy builds
    ("5-early-stop", "early_stop", _DEFAULT),  # + the early stop of every candidate's simulations
    ("6-rest-exit", "rest_speed_mm_s", _DEFAULT),  # + noisy builds move on once the tower rests
    ("7-backtrack-1", "backtracks", 1),  # + one dead end undone
    ("8-confirm", "confirm_trials", _DEFAULT),  # + the final tower confirmed
    ("9-checks-4", "checks", _DEFAULT),  # - half the tower checks per layer
    ("10-backtrack-2", "backtracks", _DEFAULT),  # + a second dead end undone (rocks' setting)
    ("11-confirm-others", "confirm_others", _DEFAULT),  # + the other towers found confirmed
)


def _ablation() -> tuple[tuple[str, dict[str, Any]], ...]:
    off = dict(_ALL_OFF)
    rungs = [("1-tower-check", dict(off))]
    for label, idea, value in _RUNGS:
        if value is _DEFAULT:
            off.pop(idea)
        else:
            off[idea] = value
        rungs.append((label, dict(off)))
    return (*rungs, ("12-backtrack-4", {"backtracks": 4}))


#: The rungs of the ablation (``benchmarks/planners_bench.py --ablation verified``), each adding
#: one idea to the one before; the last but one is the default ``verified`` planner.
ABLATION: tuple[tuple[str, dict[str, Any]], ...] = _ablation()
