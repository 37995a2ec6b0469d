"""The plan file: versioned JSON that a motion planner can consume.

Layout (``format: stackplan.plan``, ``version: 1``)::

    objects    {"root", "manifest_sha256", "objects": [{"id", "sha256"}]}  the objects considered
    planner    {"name", "parameters"}
    simulation the physics parameters
    seed       the integer seed of the run
    status     why the search stopped (a :class:`Status` value)
    steps      ordered placements: {"index", "object", "position", "quaternion_xyzw",
               "euler_xyz", "cost", "support_area_m2", "kinetic_energy_j", "extra"}
    tower      {"count", "height_m", "planning_seconds"}
    trace      per-layer records of the search

Positions are the object frame's origin (its centre of mass) in metres, world frame; the
ground is the plane z = 0.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from stackplan import __version__
from stackplan.assets.objectdef import ObjectSet
from stackplan.errors import PlanFileError
from stackplan.fileio import atomic_write_json, read_json
from stackplan.physics.pose import Pose
from stackplan.text import plural

PLAN_FORMAT = "stackplan.plan"
PLAN_VERSION = 1


class Status(enum.Enum):
    """Why a search stopped."""

    ALL_PLACED = "all_placed"  # every object is in the tower
    NO_VALID_CANDIDATE = "no_valid_candidate"  # no candidate of any remaining object was valid
    LIMIT_REACHED = "limit_reached"  # a layer, time or evaluation limit stopped the search


@dataclass(frozen=True)
class Placement:
    """One object placed in the tower: its target pose and the scores that chose it.

    Attributes
    ----------
    object_id : str
    pose : Pose
        Target pose of the object frame (centre of mass), world frame.
    cost : float
        The planner's cost of this placement (lower is better).
    support_area_m2 : float
        Area of the polygon of support under the object.
    kinetic_energy_j : float
        Kinetic energy after settling.
    extra : dict
        Planner-specific scores (for example stability margins), JSON-serialisable.
    """

    object_id: str
    pose: Pose
    cost: float
    support_area_m2: float
    kinetic_energy_j: float
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LayerRecord:
    """Trace of one layer of the search."""

    layer: int
    candidates: int
    valid: int
    best_cost: float | None
    chosen: str | None
    seconds: float
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """A plan with everything needed to reproduce and check it."""

    placements: tuple[Placement, ...]
    planner: str
    parameters: Mapping[str, Any]
    simulation: Mapping[str, Any]
    seed: int
    status: Status
    objects_root: str
    manifest_sha256: str
    object_hashes: Mapping[str, str]
    height_m: float
    planning_seconds: float
    trace: tuple[LayerRecord, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return len(self.placements)

    @property
    def object_ids(self) -> tuple[str, ...]:
        return tuple(p.object_id for p in self.placements)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": PLAN_FORMAT,
            "version": PLAN_VERSION,
            "stackplan_version": __version__,
            "objects": {
                "root": self.objects_root,
                "manifest_sha256": self.manifest_sha256,
                "objects": [{"id": k, "sha256": v} for k, v in self.object_hashes.items()],
            },
            "planner": {"name": self.planner, "parameters": dict(self.parameters)},
            "simulation": dict(self.simulation),
            "seed": self.seed,
            "status": self.status.value,
            "steps": [
                {
                    "index": index,
                    "object": p.object_id,
                    **p.pose.to_dict(),
                    "cost": p.cost,
                    "support_area_m2": p.support_area_m2,
                    "kinetic_energy_j": p.kinetic_energy_j,
                    "extra": dict(p.extra),
                }
                for index, p in enumerate(self.placements)
            ],
            "tower": {
                "count": self.count,
                "height_m": self.height_m,
                "planning_seconds": self.planning_seconds,
            },
            "trace": [asdict(r) for r in self.trace],
            "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "plan") -> Plan:
        """Validate and build a plan; every problem raises :class:`PlanFileError` naming it."""

        def fail(message: str) -> PlanFileError:
            return PlanFileError(f"{source}: {message}")

        if not isinstance(data, dict):
            raise fail("a plan file must hold a JSON object")
        if data.get("format") != PLAN_FORMAT:
            raise fail(f"not a stackplan plan (format is {data.get('format')!r})")
        if data.get("version") != PLAN_VERSION:
            raise fail(
                f"unsupported plan version {data.get('version')!r} (expected {PLAN_VERSION})"
            )
        for key in ("objects", "planner", "steps", "tower", "seed", "status"):
            if key not in data:
                raise fail(f"missing key {key!r}")
        try:
            status = Status(data["status"])
        except ValueError:
            raise fail(f"unknown status {data['status']!r}") from None
        objects = data["objects"]
        if not isinstance(objects, dict) or not isinstance(objects.get("objects"), list):
            raise fail("'objects' must hold a list 'objects'")
        try:
            hashes = {str(o["id"]): str(o["sha256"]) for o in objects["objects"]}
        except (KeyError, TypeError):
            raise fail("each entry of objects.objects needs 'id' and 'sha256'") from None
        steps = data["steps"]
        if not isinstance(steps, list):
            raise fail("'steps' must be a list")
        placements = []
        seen: set[str] = set()
        for index, step in enumerate(steps):
            where = f"steps[{index}]"
            if not isinstance(step, dict):
                raise fail(f"{where} must be an object")
            for key in ("object", "position", "quaternion_xyzw"):
                if key not in step:
                    raise fail(f"{where} is missing {key!r}")
            object_id = str(step["object"])
            if object_id in seen:
                raise fail(f"{where}: object {object_id!r} is placed twice")
            seen.add(object_id)
            try:
                pose = Pose.stored(step["position"], step["quaternion_xyzw"])
            except Exception as exc:
                raise fail(f"{where}: bad pose ({exc})") from None
            numbers = {}
            for key in ("cost", "support_area_m2", "kinetic_energy_j"):
                value = step.get(key, math.nan)
                try:
                    numbers[key] = float(value) if value is not None else math.nan
                except (TypeError, ValueError):
                    raise fail(f"{where}.{key} must be a number, got {value!r}") from None
            placements.append(
                Placement(
                    object_id=object_id, pose=pose, extra=dict(step.get("extra", {})), **numbers
                )
            )
        tower = data["tower"]
        if not isinstance(tower, dict):
            raise fail("'tower' must be an object")
        if tower.get("count") != len(placements):
            raise fail(
                f"tower.count is {tower.get('count')!r} but the plan has "
                f"{plural(len(placements), 'step')}"
            )
        planner = data["planner"]
        if not isinstance(planner, dict) or "name" not in planner:
            raise fail("'planner' needs a 'name'")
        try:
            seed = int(data["seed"])
            height = float(tower.get("height_m", 0.0))
            seconds = float(tower.get("planning_seconds", 0.0))
        except (TypeError, ValueError):
            raise fail("seed, tower.height_m and tower.planning_seconds must be numbers") from None
        trace = []
        for record in data.get("trace", []):
            try:
                trace.append(LayerRecord(**record))
            except TypeError:
                raise fail(f"malformed trace record {record!r}") from None
        return cls(
            placements=tuple(placements),
            planner=str(planner["name"]),
            parameters=dict(planner.get("parameters", {})),
            simulation=dict(data.get("simulation", {})),
            seed=seed,
            status=status,
            objects_root=str(objects.get("root", "")),
            manifest_sha256=str(objects.get("manifest_sha256", "")),
            object_hashes=hashes,
            height_m=height,
            planning_seconds=seconds,
            trace=tuple(trace),
            extra=dict(data.get("extra", {})),
        )


def save_plan(plan: Plan, path: str | Path) -> Path:
    """Write ``plan`` to ``path`` atomically."""
    return atomic_write_json(path, plan.to_dict())


def load_plan(path: str | Path) -> Plan:
    """Read and validate a plan file."""
    data = read_json(path, what="plan file")
    return Plan.from_dict(data, source=str(path))


def resolve_plan_objects(
    plan: Plan,
    objects: ObjectSet,
    *,
    source: str = "plan",
    ids: Sequence[str] | None = None,
) -> list:
    """The :class:`ObjectDef` of each placement (or of each of ``ids``), checking that no
    object changed since planning."""
    resolved = []
    for object_id in plan.object_ids if ids is None else ids:
        obj = objects.get(object_id)
        expected = plan.object_hashes.get(object_id)
        if expected and expected != obj.sha256:
            raise PlanFileError(
                f"{source}: object {obj.id!r} changed since the plan was made "
                f"({obj.folder / 'object.json'} has another hash)"
            )
        resolved.append(obj)
    return resolved


def load_plan_object_set(
    plan: Plan, objects_root: str | Path | None = None, *, source: str = "plan"
) -> ObjectSet:
    """The plan's objects set, from ``objects_root`` or the path in the plan."""
    from stackplan.assets.objectdef import load_object_set

    root = objects_root if objects_root is not None else plan.objects_root
    if not root:
        raise PlanFileError(f"{source}: the plan names no objects folder; pass one")
    return load_object_set(root)


def load_plan_objects(
    plan: Plan, objects_root: str | Path | None = None, *, source: str = "plan"
) -> tuple[ObjectSet, list]:
    """The plan's objects set (:func:`load_plan_object_set`) and the definition of each
    placement, hash-checked (:func:`resolve_plan_objects`)."""
    object_set = load_plan_object_set(plan, objects_root, source=source)
    return object_set, resolve_plan_objects(plan, object_set, source=source)


def tower_height(placement_tops: Sequence[float]) -> float:
    """Height of a tower given the top z of each placed object's bounding box."""
    return float(max(placement_tops, default=0.0))
