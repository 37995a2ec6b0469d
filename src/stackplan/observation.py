"""The tower as observed: objects already placed and their poses, as a perception system would
report them, and the checks that say whether such a tower can be planned on.

File layout (``format: stackplan.observation``, ``version: 1``), JSON, world frame::

    {
      "format": "stackplan.observation",
      "version": 1,
      "objects": [
        {"object": "stone_119", "position": [x, y, z], "quaternion_xyzw": [x, y, z, w]},
        ...
      ]
    }

``objects`` lists the objects in the order they were placed (bottom first). A position is the
object frame's origin (its centre of mass, as in a plan file) in metres; the quaternion is
pybullet's order, scalar last, and must be of unit length within
:data:`QUATERNION_TOLERANCE` (it is normalised). Each entry may carry an ``extra`` object
(ignored). The ground is the plane z = 0.

:func:`load_observation` checks the file (every problem is one line naming the file and the
entry); :func:`check_observation` checks the tower in physics: no observed object may lie
deeper than a tolerance inside another or the ground, and the tower, built from the observed
poses as ``stackplan verify`` builds a plan (every object dynamic, released at its pose and
left to settle, then held), must stand.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stackplan.assets.objectdef import ObjectDef, ObjectSet
from stackplan.errors import ObservationError
from stackplan.fileio import atomic_write_json, read_json
from stackplan.physics.build import BuildParams, build_tower
from stackplan.physics.pose import Pose
from stackplan.physics.world import SimParams, World
from stackplan.planfile import Placement

OBSERVATION_FORMAT = "stackplan.observation"
OBSERVATION_VERSION = 1
#: How far from 1 the norm of an observed quaternion may be (it is then normalised).
QUATERNION_TOLERANCE = 1e-3
#: Default depth (mm) an observed object may lie inside another or the ground: perception
#: errors of a few millimetres make neighbours overlap a little; deeper is a wrong observation.
INTERSECTION_TOLERANCE_MM = 3.0


@dataclass(frozen=True)
class Observation:
    """One object of the observed tower: its id and its pose (centre of mass, world frame)."""

    object_id: str
    pose: Pose


def observation_to_dict(observed: Sequence[Observation]) -> dict[str, Any]:
    """The file contents for ``observed`` (bottom first)."""
    return {
        "format": OBSERVATION_FORMAT,
        "version": OBSERVATION_VERSION,
        "objects": [
            {
                "object": o.object_id,
                "position": [float(v) for v in o.pose.position],
                "quaternion_xyzw": [float(v) for v in o.pose.quaternion_xyzw],
            }
            for o in observed
        ],
    }


def observations_of(placements: Sequence[Placement]) -> tuple[Observation, ...]:
    """The steps of a plan as an exact observation (each object at its planned pose)."""
    return tuple(Observation(p.object_id, p.pose) for p in placements)


def save_observation(observed: Sequence[Observation], path: str | Path) -> Path:
    """Write ``observed`` to ``path`` atomically."""
    return atomic_write_json(path, observation_to_dict(observed))


def _numbers(value: Any, size: int, what: str, fail) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != size:
        raise fail(f"{what} must be a list of {size} numbers, got {value!r}")
    try:
        array = np.array([float(v) for v in value if not isinstance(v, bool)])
    except (TypeError, ValueError):
        raise fail(f"{what} must be a list of {size} numbers, got {value!r}") from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise fail(f"{what} must be a list of {size} finite numbers, got {value!r}")
    return array


def observation_from_dict(
    data: Any, object_set: ObjectSet | None = None, *, source: str = "observation"
) -> tuple[Observation, ...]:
    """Validate file contents; every problem raises :class:`ObservationError` naming
    ``source`` and the entry. With ``object_set`` every id must name one of its objects."""

    def fail(message: str) -> ObservationError:
        return ObservationError(f"{source}: {message}")

    if not isinstance(data, dict):
        raise fail("an observation file must hold a JSON object")
    if data.get("format") != OBSERVATION_FORMAT:
        raise fail(
            f"not a stackplan observation (format is {data.get('format')!r}, "
            f"expected {OBSERVATION_FORMAT!r})"
        )
    if data.get("version") != OBSERVATION_VERSION:
        raise fail(
            f"unsupported observation version {data.get('version')!r} "
            f"(expected {OBSERVATION_VERSION})"
        )
    entries = data.get("objects")
    if not isinstance(entries, list):
        raise fail("missing list 'objects'")
    known = set(object_set.ids) if object_set is not None else None
    observed: list[Observation] = []
    seen: dict[str, int] = {}
    for index, entry in enumerate(entries):
        where = f"objects[{index}]"
        if not isinstance(entry, dict):
            raise fail(f"{where} must be an object")
        for key in ("object", "position", "quaternion_xyzw"):
            if key not in entry:
                raise fail(f"{where} is missing {key!r}")
        object_id = entry["object"]
        if not isinstance(object_id, str) or not object_id:
            raise fail(f"{where}.object must be an object id (a string), got {object_id!r}")
        where = f"objects[{index}] ({object_id})"
        if object_id in seen:
            first = seen[object_id]
            raise fail(f"{where}: object {object_id!r} is observed twice (objects[{first}])")
        if known is not None and object_id not in known:
            raise fail(f"{where}: no object {object_id!r} in the objects set {object_set.root}")
        seen[object_id] = index
        position = _numbers(entry["position"], 3, f"{where}.position", fail)
        quaternion = _numbers(entry["quaternion_xyzw"], 4, f"{where}.quaternion_xyzw", fail)
        norm = float(np.linalg.norm(quaternion))
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise fail(
                f"{where}.quaternion_xyzw has norm {norm:.4g}: expected a unit quaternion "
                "(x, y, z, w)"
            )
        observed.append(Observation(object_id, Pose(position, quaternion)))
    return tuple(observed)


def load_observation(
    path: str | Path, object_set: ObjectSet | None = None
) -> tuple[Observation, ...]:
    """Read and validate an observation file (see the module docstring)."""
    data = read_json(path, what="observation file")
    return observation_from_dict(data, object_set, source=str(path))


def _signed_distance_m(world: World, uid_a: int, uid_b: int, probe_m: float) -> float:
    """Smallest signed distance between two bodies (negative inside), ``probe_m`` if farther."""
    points = world.client.getClosestPoints(uid_a, uid_b, probe_m)
    return min((float(p[8]) for p in points), default=probe_m)


def check_observation(
    observed: Sequence[Observation],
    objects: Sequence[ObjectDef],
    *,
    simulation: SimParams | None = None,
    tolerance_mm: float = INTERSECTION_TOLERANCE_MM,
    params: BuildParams | None = None,
    source: str = "observation",
) -> None:
    """Raise :class:`ObservationError` when the observed tower cannot be planned on.

    ``objects`` are the definitions of ``observed``, in order. Fails when an observed object
    lies deeper than ``tolerance_mm`` inside another or the ground (full definitions), or when
    the tower built from the observed poses (``params``, verify's build by default) does not
    stand.
    """
    if len(objects) != len(observed):
        raise ObservationError(f"{source}: {len(observed)} objects observed, {len(objects)} given")
    if not observed:
        return
    simulation = simulation or SimParams()
    params = params or BuildParams()
    tolerance_m = tolerance_mm / 1000.0
    names = [f"objects[{i}] ({o.object_id})" for i, o in enumerate(observed)]
    with World(simulation) as world:
        bodies = [
            world.add(obj, definition=params.definition, pose=o.pose)
            for o, obj in zip(observed, objects, strict=True)
        ]
        for i, body in enumerate(bodies):
            depth = -_signed_distance_m(world, body.uid, world.ground_uid, 0.01)
            if depth > tolerance_m:
                raise ObservationError(
                    f"{source}: {names[i]} lies {depth * 1000:.1f} mm inside the ground "
                    f"(tolerance {tolerance_mm:g} mm)"
                )
            for j in range(i):
                depth = -_signed_distance_m(world, body.uid, bodies[j].uid, 0.01)
                if depth > tolerance_m:
                    raise ObservationError(
                        f"{source}: {names[i]} intersects {names[j]} by {depth * 1000:.1f} mm "
                        f"(tolerance {tolerance_mm:g} mm)"
                    )
    placements = [Placement(o.object_id, o.pose, 0.0, 0.0, 0.0) for o in observed]
    result = build_tower(placements, objects, params, simulation)
    failed = [m for m in result.motions if not m.stands]
    if failed:
        what = ", ".join(
            f"{names[m.index]} {m.failure} ({m.displacement_mm:.1f} mm, {m.rotation_deg:.1f} deg)"
            for m in failed
        )
        raise ObservationError(f"{source}: the observed tower does not stand: {what}")


__all__ = [
    "INTERSECTION_TOLERANCE_MM",
    "OBSERVATION_FORMAT",
    "OBSERVATION_VERSION",
    "Observation",
    "check_observation",
    "load_observation",
    "observation_from_dict",
    "observation_to_dict",
    "observations_of",
    "save_observation",
]
