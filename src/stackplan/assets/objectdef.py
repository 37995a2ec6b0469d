"""Reading object definitions (``object.json``) and objects sets (``objects.json``)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stackplan.errors import InputFileError
from stackplan.fileio import read_json, sha256_file

OBJECT_JSON_NAME = "object.json"
MANIFEST_NAME = "objects.json"
OBJECT_FORMAT = "stackplan.object"
MANIFEST_FORMAT = "stackplan.objects"
FORMAT_VERSION = 1
#: The object's surface points (``files.surface_points``), written by preprocessing.
SURFACE_POINTS_NAME = "surface.npy"

#: Lateral friction coefficient of an object. pybullet multiplies the two bodies' coefficients
#: at a contact, so two stones of 0.8 grip like 0.64, within the 0.6 to 0.7 measured for rock on
#: rock (0.4 gave 0.16: a box slid on a 9 degree slope).
DEFAULT_FRICTION = 0.8
DEFAULT_RESTITUTION = 0.1


@dataclass(frozen=True)
class ObjectDef:
    """The fixed definition of one rigid object (never its simulation state).

    All quantities are SI and expressed in the object frame (origin at the centre of mass, axes
    along the principal axes of inertia).

    Attributes
    ----------
    id : str
        Unique name of the object within its set.
    folder : Path
        The object's folder.
    mass_kg, volume_m3 : float
        Mass and volume.
    inertia_diagonal_kg_m2 : (3,) float
        Principal moments of inertia about the centre of mass.
    bounds_m : (2, 3) float
        Axis-aligned bounding box of the full mesh in the object frame (min row, max row).
    friction, restitution : float
        Lateral friction coefficient and restitution used by the physics world.
    convex_urdf, full_urdf, mesh_path : Path
        The coarse (fast) and fine (precise) definitions, and the full surface mesh.
    sha256 : str
        Hash of ``object.json``; plan files record it so a changed object is detected.
    metadata : dict
        The whole ``object.json``.
    """

    id: str
    folder: Path
    mass_kg: float
    volume_m3: float
    inertia_diagonal_kg_m2: np.ndarray
    bounds_m: np.ndarray
    friction: float
    restitution: float
    convex_urdf: Path
    full_urdf: Path
    mesh_path: Path
    sha256: str
    metadata: Mapping[str, Any] = field(repr=False, compare=False)

    @property
    def extents_m(self) -> np.ndarray:
        """(3,) float: size of the bounding box in the object frame."""
        return self.bounds_m[1] - self.bounds_m[0]

    def urdf(self, definition: str) -> Path:
        """The URDF of ``definition``: ``"convex"`` (fast) or ``"full"`` (precise)."""
        if definition == "convex":
            return self.convex_urdf
        if definition == "full":
            return self.full_urdf
        raise ValueError(f"definition must be 'convex' or 'full', got {definition!r}")

    def load_mesh(self):  # -> trimesh.Trimesh
        """The full surface mesh in the object frame (loaded on demand)."""
        import trimesh

        return trimesh.load(self.mesh_path, force="mesh", process=False)


def _require(data: Mapping[str, Any], key: str, path: Path) -> Any:
    if key not in data:
        raise InputFileError(f"{path}: missing key {key!r}")
    return data[key]


def _positive(value: Any, key: str, path: Path) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: {key} must be a number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise InputFileError(f"{path}: {key} must be positive and finite, got {value!r}")
    return number


def _array(value: Any, shape: tuple[int, ...], key: str, path: Path) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: {key} must be numbers of shape {shape}") from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InputFileError(f"{path}: {key} must be finite numbers of shape {shape}")
    return array


def load_object(folder: str | Path) -> ObjectDef:
    """Load one object definition from its folder (or from its ``object.json``)."""
    folder = Path(folder)
    json_path = folder if folder.name == OBJECT_JSON_NAME else folder / OBJECT_JSON_NAME
    folder = json_path.parent
    data = read_json(json_path, what="object definition")
    if not isinstance(data, dict):
        raise InputFileError(f"{json_path}: object definition must be a JSON object")
    files = _require(data, "files", json_path)
    paths = {}
    for key in ("convex_urdf", "full_urdf", "mesh"):
        rel = _require(files, key, json_path)
        path = folder / rel
        if not path.is_file():
            raise InputFileError(f"{json_path}: files.{key} {rel!r} does not exist")
        paths[key] = path
    inertia = _array(
        _require(data, "inertia_diagonal_kg_m2", json_path),
        (3,),
        "inertia_diagonal_kg_m2",
        json_path,
    )
    if np.any(inertia <= 0):
        raise InputFileError(f"{json_path}: inertia_diagonal_kg_m2 must be positive")
    physics = data.get("physics", {})
    return ObjectDef(
        id=str(_require(data, "id", json_path)),
        folder=folder,
        mass_kg=_positive(_require(data, "mass_kg", json_path), "mass_kg", json_path),
        volume_m3=_positive(_require(data, "volume_m3", json_path), "volume_m3", json_path),
        inertia_diagonal_kg_m2=inertia,
        bounds_m=_array(_require(data, "bounds_m", json_path), (2, 3), "bounds_m", json_path),
        friction=float(physics.get("friction", DEFAULT_FRICTION)),
        restitution=float(physics.get("restitution", DEFAULT_RESTITUTION)),
        convex_urdf=paths["convex_urdf"],
        full_urdf=paths["full_urdf"],
        mesh_path=paths["mesh"],
        sha256=sha256_file(json_path),
        metadata=data,
    )


def fine_part_meshes(folder: Path, files: Mapping[str, Any]) -> list:  # list[trimesh.Trimesh]
    """The fine convex parts that ``files`` (``object.json``'s) lists, loaded from their OBJ
    files in ``folder`` as physics and the planner see them; the full mesh when none is listed
    or found."""
    import trimesh

    parts = [
        trimesh.load(folder / name, force="mesh", process=False)
        for name in files.get("fine_parts", [])
        if (folder / name).is_file()
    ]
    return parts or [trimesh.load(folder / files["mesh"], force="mesh", process=False)]


def stored_surface_points(obj: ObjectDef, spacing_m: float) -> np.ndarray | None:
    """The surface points ``object.json`` lists (``files.surface_points``), (n, 3) float64 in
    the object frame, if they were stored at ``spacing_m``; None when they were not (an object
    preprocessed before they were stored, or at another spacing).

    Raises
    ------
    InputFileError
        A malformed entry, or a listed file that is missing or not an (n, 3) array of finite
        float64 numbers.
    """
    json_path = obj.folder / OBJECT_JSON_NAME
    entry = obj.metadata.get("files", {}).get("surface_points")
    if entry is None:
        return None
    if (
        not isinstance(entry, dict)
        or not isinstance(entry.get("file"), str)
        or not isinstance(entry.get("spacing_m"), int | float)
    ):
        raise InputFileError(
            f"{json_path}: files.surface_points must be {{'file': NAME, 'spacing_m': NUMBER}}"
        )
    if float(entry["spacing_m"]) != spacing_m:
        return None
    path = obj.folder / entry["file"]
    if not path.is_file():
        raise InputFileError(f"{path}: surface points file not found (files.surface_points)")
    try:
        with path.open("rb") as stream:
            if stream.read(6) != b"\x93NUMPY":  # np.load would call it pickled data
                raise InputFileError(f"{path}: not a .npy array of surface points (no .npy header)")
            stream.seek(0)
            points = np.load(stream, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputFileError(f"{path}: not a .npy array of surface points ({reason})") from None
    if points.dtype != np.float64 or points.ndim != 2 or not len(points) or points.shape[1] != 3:
        raise InputFileError(
            f"{path}: surface points must be float64 of shape (n, 3), got {points.dtype} of "
            f"shape {points.shape}"
        )
    if not np.all(np.isfinite(points)):
        raise InputFileError(f"{path}: surface points must be finite (NaN or infinity found)")
    return points


@dataclass(frozen=True)
class ObjectSet:
    """A loaded objects set: the manifest and its objects, in manifest order."""

    root: Path
    objects: tuple[ObjectDef, ...]
    manifest: Mapping[str, Any] = field(repr=False)
    manifest_sha256: str = ""

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self) -> Iterator[ObjectDef]:
        return iter(self.objects)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(obj.id for obj in self.objects)

    def get(self, object_id: str) -> ObjectDef:
        """The object named ``object_id``; :class:`InputFileError` if the set has none."""
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise InputFileError(f"{self.root / MANIFEST_NAME}: no object with id {object_id!r}")

    def subset(self, ids: Sequence[str]) -> tuple[ObjectDef, ...]:
        return tuple(self.get(i) for i in ids)


def load_object_set(root: str | Path) -> ObjectSet:
    """Load an objects set from its folder (or its ``objects.json``)."""
    root = Path(root)
    manifest_path = root if root.name == MANIFEST_NAME else root / MANIFEST_NAME
    root = manifest_path.parent
    if not root.exists():
        raise InputFileError(f"{root}: objects folder not found")
    manifest = read_json(manifest_path, what="objects manifest")
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        raise InputFileError(f"{manifest_path}: not a stackplan objects manifest")
    entries = manifest.get("objects")
    if not isinstance(entries, list) or not entries:
        raise InputFileError(f"{manifest_path}: the manifest lists no objects")
    objects = []
    for entry in entries:
        if not isinstance(entry, dict) or "folder" not in entry:
            raise InputFileError(f"{manifest_path}: malformed object entry {entry!r}")
        objects.append(load_object(root / entry["folder"]))
    ids = [o.id for o in objects]
    if len(set(ids)) != len(ids):
        raise InputFileError(f"{manifest_path}: duplicate object ids")
    return ObjectSet(
        root=root,
        objects=tuple(objects),
        manifest=manifest,
        manifest_sha256=sha256_file(manifest_path),
    )
