"""The geometric preprocessing pipeline (paper, section 3.1): a scan, or a folder of
single-object mesh files, in; an objects set out.

Stages, each a function of data in and data out:

1. :func:`stackplan.geometry.scanio.read_scan` reads the scan (mesh or bare points) in metres;
2. :func:`split_scene` turns it into objects: a mesh scene is split into connected components
   and its ground slab or plane dropped; a point cloud is down-sampled, cleaned of outliers,
   its ground plane removed (RANSAC) and clustered; pieces smaller than ``min_size_m`` are
   dropped and reported. A folder instead gives one object per file
   (:mod:`stackplan.geometry.objectfiles`: the file's largest connected component, its id the
   file's stem, no ground removal). Either way the result is a :class:`PipelineInput`;
3. :func:`process_object` reconstructs a cluster's closed surface, repairs a mesh, computes
   its mass properties, moves it into its object frame and decomposes it into coarse and fine
   convex parts (cached by a hash of the object's input and the parameters, so an unchanged
   object is not processed again);
4. :func:`preprocess_scan` runs 3 on all cores, writes every object folder and the manifest into
   a temporary folder and moves it into place only when all is done.

:func:`demo_objects` preprocesses the real stones shipped with the package into a cache folder.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import shutil
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from importlib import resources
from multiprocessing import current_process, get_context
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh

from stackplan import __version__, library_versions, paramcheck
from stackplan.assets import ObjectSet, load_object_set, write_manifest, write_object_folder
from stackplan.assets.objectdef import DEFAULT_FRICTION, DEFAULT_RESTITUTION
from stackplan.errors import GeometryError, ParameterError, StackplanError
from stackplan.fileio import atomic_directory, atomic_write_bytes, sha256_file
from stackplan.geometry import pointcloud
from stackplan.geometry.decompose import DecompositionParams, decompose
from stackplan.geometry.massprops import MassProperties, close_mesh, principal_frame
from stackplan.geometry.objectfiles import folder_sha256, list_object_files, read_object_file
from stackplan.geometry.scanio import Scan, read_scan
from stackplan.geometry.split import Fragment, ground_component, split_components
from stackplan.text import plural

log = logging.getLogger(__name__)

#: The demo stones shipped with the package: a folder of real scanned stones, in centimetres
#: (see data/stones/README.md).
DEMO_STONES = "stones"


@dataclass(frozen=True)
class ReconstructionParams:
    """Point-cloud stages: down-sampling, outliers, ground plane, clustering, surface."""

    voxel_m: float = field(
        default=0.002, metadata={"help": "down-sampling cell size of a point cloud, metres"}
    )
    outlier_std_ratio: float = field(
        default=3.0, metadata={"help": "outlier cut: mean neighbour distance above mean + k std"}
    )
    ground_threshold_m: float = field(
        default=0.0025, metadata={"help": "RANSAC inlier distance of the ground plane, metres"}
    )
    ground_min_fraction: float = field(
        default=0.2, metadata={"help": "smallest share of points that makes a plane the ground"}
    )
    ransac_iterations: int = field(default=300, metadata={"help": "RANSAC plane hypotheses"})
    ransac_seed: int = field(default=0, metadata={"help": "seed of the RANSAC sampling"})
    cluster_distance_m: float = field(
        default=0.01, metadata={"help": "points closer than this belong to one object, metres"}
    )
    surface_resolution: int = field(
        default=64, metadata={"help": "reconstruction grid cells along an object's extent"}
    )
    surface_faces: int = field(
        default=3000, metadata={"help": "reconstructed surfaces are decimated to this many faces"}
    )

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        for key in ("voxel_m", "ground_threshold_m", "cluster_distance_m", "outlier_std_ratio"):
            value = getattr(self, key)
            if not np.isfinite(value) or value <= 0:
                raise ParameterError(f"{key} must be positive, got {value}")
        if not 0 < self.ground_min_fraction < 1:
            raise ParameterError(
                f"ground_min_fraction must be in (0, 1), got {self.ground_min_fraction}"
            )
        if self.ransac_iterations < 1 or not 8 <= self.surface_resolution <= 512:
            raise ParameterError("ransac_iterations >= 1 and surface_resolution in 8..512")


@dataclass(frozen=True)
class PreprocessParams:
    """Parameters of the whole pipeline; saved into every ``objects.json``."""

    units: Literal["m", "cm", "mm"] = field(
        default="m", metadata={"help": "unit of the scan's coordinates"}
    )
    density_kg_m3: float = field(default=2650.0, metadata={"help": "uniform density, kg/m^3"})
    friction: float = field(default=DEFAULT_FRICTION, metadata={"help": "lateral friction"})
    restitution: float = field(default=DEFAULT_RESTITUTION, metadata={"help": "restitution"})
    min_size_m: float = field(
        default=0.02, metadata={"help": "pieces whose largest extent is smaller are dropped"}
    )
    max_size_m: float = field(
        default=5.0, metadata={"help": "an object larger than this is an error (wrong units?)"}
    )
    remove_ground: bool = field(
        default=True, metadata={"help": "detect and drop a ground plane or slab"}
    )
    close_resolution: int = field(
        default=64, metadata={"help": "grid cells of the closed surface of an open mesh"}
    )
    decomposition: DecompositionParams = field(default_factory=DecompositionParams)
    reconstruction: ReconstructionParams = field(default_factory=ReconstructionParams)

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        if self.units not in ("m", "cm", "mm"):
            raise ParameterError(f"units must be m, cm or mm, got {self.units!r}")
        if not np.isfinite(self.density_kg_m3) or self.density_kg_m3 <= 0:
            raise ParameterError(f"density must be positive, got {self.density_kg_m3}")
        if not 0 <= self.friction <= 10 or not 0 <= self.restitution <= 1:
            raise ParameterError("friction must be in [0, 10] and restitution in [0, 1]")
        if not 0 <= self.min_size_m < self.max_size_m:
            raise ParameterError(
                f"need 0 <= min_size_m < max_size_m, got {self.min_size_m}, {self.max_size_m}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def object_key(self) -> dict[str, Any]:
        """The parameters that change one object's definition (the cache key's part)."""
        return {
            "density_kg_m3": self.density_kg_m3,
            "close_resolution": self.close_resolution,
            "decomposition": self.decomposition.to_dict(),
            "format": 1,
        }


@dataclass(frozen=True)
class PreprocessEvent:
    """Progress of a run: ``done`` of ``total`` objects finished in ``stage``."""

    stage: str
    done: int
    total: int
    object_id: str | None = None


PreprocessProgress = Callable[[PreprocessEvent], None]


@dataclass(frozen=True)
class ObjectPoints:
    """One object of a point cloud before its surface is reconstructed (done per object, in
    the workers).

    Attributes
    ----------
    points : (n, 3) float
        The object's cluster, scan frame, metres.
    ground : Plane or None
        The removed ground plane, which closes the object's underside.
    """

    points: np.ndarray
    ground: pointcloud.Plane | None


ObjectInput = trimesh.Trimesh | ObjectPoints


@dataclass(frozen=True)
class SceneObjects:
    """What :func:`split_scene` found.

    Attributes
    ----------
    meshes : list of trimesh.Trimesh or ObjectPoints
        One item per object, scan frame, metres: a mesh piece (perhaps still open) or the
        points of a cluster of a point cloud.
    dropped : list of Fragment
        Pieces that did not become objects (ground, small fragments).
    kind : str
        ``"mesh"`` or ``"point-cloud"``.
    ground : dict or None
        How the ground was found (plane or component), if it was.
    notes : list of str
    """

    meshes: list[ObjectInput]
    dropped: list[Fragment]
    kind: str
    ground: dict | None
    notes: list[str]


@dataclass(frozen=True)
class InputObject:
    """One object to process, and where it came from.

    Attributes
    ----------
    object_id : str
    item : trimesh.Trimesh or ObjectPoints
        Scan frame, metres.
    name : str
        Named in error messages: the object id, or the file it came from.
    source : dict
        ``object.json``'s ``source``: the file read and its SHA-256, kind, units.
    notes : tuple of str
        What reading it changed (pieces of its file dropped).
    """

    object_id: str
    item: ObjectInput
    name: str
    source: dict[str, Any]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class PipelineInput:
    """What a scene file or a folder of object files gave the per-object stage.

    Attributes
    ----------
    objects : list of InputObject
    dropped : list of Fragment
        Pieces that did not become objects.
    source : dict
        The manifest's ``source``: the scan or folder, its SHA-256, kind, units.
    ground : dict or None
    notes : list of str
    """

    objects: list[InputObject]
    dropped: list[Fragment]
    source: dict[str, Any]
    ground: dict | None
    notes: list[str]


@dataclass(frozen=True)
class PreprocessResult:
    """The outcome of :func:`preprocess_scan`.

    Attributes
    ----------
    objects : ObjectSet
        The written set, loaded back.
    dropped : tuple of Fragment
    reused : tuple of str
        Ids of objects taken from the cache instead of being decomposed again.
    """

    objects: ObjectSet
    dropped: tuple[Fragment, ...]
    reused: tuple[str, ...]

    @property
    def root(self) -> Path:
        return self.objects.root


def _fragment(index: int, reason: str, vertices: np.ndarray) -> Fragment:
    extent = float(np.max(np.ptp(vertices, axis=0))) if len(vertices) else 0.0
    centroid = vertices.mean(axis=0) if len(vertices) else np.zeros(3)
    return Fragment(index, reason, extent, centroid, len(vertices))


def _check_size(path: Path, size: float, what: str, params: PreprocessParams) -> None:
    if size > params.max_size_m:
        raise GeometryError(
            f"{path}: {what} is {size:.4g} m across, larger than max_size_m "
            f"{params.max_size_m} m; are --units right (got {params.units!r})?"
        )


def split_mesh_scene(scan: Scan, params: PreprocessParams) -> SceneObjects:
    """Connected components of a mesh scan; ground and small pieces dropped."""
    components = split_components(scan.mesh())
    dropped: list[Fragment] = []
    ground = None
    skip: set[int] = set()
    if params.remove_ground:
        index = ground_component(components)
        if index is not None:
            skip.add(index)
            dropped.append(_fragment(index, "ground", components[index].vertices))
            ground = {"method": "flat component under the others", "component": index}
    meshes = []
    for index, part in enumerate(components):
        if index in skip:
            continue
        size = float(np.max(part.extents))
        if size < params.min_size_m:
            dropped.append(_fragment(index, "below size threshold", part.vertices))
            continue
        _check_size(scan.path, size, f"object {len(meshes)}", params)
        meshes.append(part)
    return SceneObjects(meshes, dropped, "mesh", ground, [])


def split_point_cloud(scan: Scan, params: PreprocessParams) -> SceneObjects:
    """Objects reconstructed from a bare point cloud (see :mod:`stackplan.geometry.pointcloud`)."""
    rp = params.reconstruction
    rng = np.random.default_rng(rp.ransac_seed)
    extent = float(np.max(np.ptp(scan.vertices, axis=0)))
    if extent / rp.voxel_m > 1e6:
        raise GeometryError(
            f"{scan.path}: the scan is {extent:.4g} m across, over a million {rp.voxel_m} m "
            f"cells; are --units right (got {params.units!r})?"
        )
    points = pointcloud.voxel_downsample(scan.vertices, rp.voxel_m)
    if len(points) < 20:
        raise GeometryError(
            f"{scan.path}: too few distinct points ({len(points)}) on a {rp.voxel_m} m grid; "
            f"are --units right (got {params.units!r})?"
        )
    spacing = pointcloud.median_spacing(points, rng)
    if spacing > rp.cluster_distance_m:
        raise GeometryError(
            f"{scan.path}: neighbouring points are {spacing:.3g} m apart (median), more than "
            f"cluster_distance_m {rp.cluster_distance_m} m; are --units right "
            f"(got {params.units!r}) or is the scan too sparse?"
        )
    keep = pointcloud.remove_outliers(points, std_ratio=rp.outlier_std_ratio)
    notes = [f"{plural(int(np.count_nonzero(~keep)), 'outlier point')} removed"]
    points = points[keep]
    plane = None
    ground = None
    dropped: list[Fragment] = []
    if params.remove_ground:
        candidate, inliers = pointcloud.fit_plane_ransac(
            points, rng, threshold_m=rp.ground_threshold_m, iterations=rp.ransac_iterations
        )
        fraction = float(np.mean(inliers))
        if fraction >= rp.ground_min_fraction:
            plane = candidate
            below = candidate.height(points) < 0
            dropped.append(_fragment(-1, "ground", points[inliers]))
            points = points[~inliers & ~below]
            ground = {"method": "RANSAC plane", "inlier_fraction": fraction, **plane.to_dict()}
            under = int(np.count_nonzero(below & ~inliers))
            notes.append(f"{plural(under, 'point')} below the ground removed")
    labels = pointcloud.cluster_points(points, distance_m=rp.cluster_distance_m)
    meshes = []
    for label in range(int(labels.max()) + 1 if len(labels) else 0):
        cluster = points[labels == label]
        size = float(np.max(np.ptp(cluster, axis=0)))
        if size < params.min_size_m or len(cluster) < 50:
            dropped.append(_fragment(label, "below size threshold", cluster))
            continue
        _check_size(scan.path, size, f"object {len(meshes)}", params)
        meshes.append(ObjectPoints(cluster, plane))
    return SceneObjects(meshes, dropped, "point-cloud", ground, notes)


def split_scene(scan: Scan, params: PreprocessParams) -> SceneObjects:
    """Object meshes of a scan (mesh or point cloud); raises if none is left."""
    if scan.is_point_cloud:
        found = split_point_cloud(scan, params)
    else:
        found = split_mesh_scene(scan, params)
    if not found.meshes:
        raise GeometryError(
            f"{scan.path}: no object above the size threshold ({params.min_size_m} m); "
            f"{plural(len(found.dropped), 'piece')} dropped"
        )
    return found


def read_scene_input(scan_path: str | os.PathLike[str], params: PreprocessParams) -> PipelineInput:
    """The objects of one scene file (:func:`read_scan`, then :func:`split_scene`), named
    ``obj_000``, ``obj_001``, ..."""
    scan = read_scan(scan_path, units=params.units)
    found = split_scene(scan, params)
    source = {
        "scan": str(scan.path),
        "scan_sha256": sha256_file(scan.path),
        "kind": found.kind,
        "units": params.units,
    }
    ids = [f"obj_{index:03d}" for index in range(len(found.meshes))]
    # errors about an object name the scan it came from: "rocks.obj: obj_000: zero volume ..."
    objects = [
        InputObject(object_id, item, f"{scan.path}: {object_id}", source)
        for object_id, item in zip(ids, found.meshes, strict=True)
    ]
    return PipelineInput(objects, found.dropped, source, found.ground, found.notes)


def read_folder_input(folder: str | os.PathLike[str], params: PreprocessParams) -> PipelineInput:
    """One object per mesh file of ``folder`` (see :mod:`stackplan.geometry.objectfiles`): its
    largest connected component, its id the file's stem, in name order; no ground removal.

    Raises
    ------
    InputFileError
        An empty folder, no mesh file in it, a malformed file (named), two files for one id.
    GeometryError
        A file's object smaller than ``min_size_m`` or larger than ``max_size_m``.
    """
    folder = Path(folder)
    files = [read_object_file(path, units=params.units) for path in list_object_files(folder)]
    objects = []
    dropped: list[Fragment] = []
    for item in files:
        size = float(np.max(item.mesh.extents))
        if size < params.min_size_m:
            raise GeometryError(
                f"{item.path}: the object is {size:.4g} m across, smaller than min_size_m "
                f"{params.min_size_m} m; are --units right (got {params.units!r})?"
            )
        _check_size(item.path, size, "the object", params)
        notes: tuple[str, ...] = ()
        if item.dropped:
            largest = max(piece.size_m for piece in item.dropped)
            notes = (
                f"{len(item.dropped)} smaller pieces of the file dropped "
                f"(largest {100 * largest:.1f} cm across)",
            )
        source = {
            "scan": str(item.path),
            "scan_sha256": item.sha256,
            "kind": "mesh",
            "units": params.units,
            "folder": str(folder),
        }
        objects.append(InputObject(item.object_id, item.mesh, str(item.path), source, notes))
        dropped.extend(item.dropped)
    source = {
        "folder": str(folder),
        "folder_sha256": folder_sha256({item.path.name: item.sha256 for item in files}),
        "files": len(files),
        "kind": "mesh files",
        "units": params.units,
    }
    return PipelineInput(objects, dropped, source, None, [])


# ----------------------------------------------------------------------------- one object


@dataclass(frozen=True)
class ObjectResult:
    """One processed object, in its object frame.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The closed full mesh.
    convex_parts, fine_parts : list of trimesh.Trimesh
    props : MassProperties
    notes : list of str
    seconds : float
        Time spent computing it (0 when it came from the cache).
    """

    mesh: trimesh.Trimesh
    convex_parts: list[trimesh.Trimesh]
    fine_parts: list[trimesh.Trimesh]
    props: MassProperties
    notes: list[str]
    seconds: float


def object_hash(item: ObjectInput, params: PreprocessParams) -> str:
    """SHA-256 of an object's input (mesh vertices and faces, or cluster points and ground
    plane) and of the parameters that shape its definition."""
    digest = hashlib.sha256()
    key = params.object_key()
    if isinstance(item, ObjectPoints):
        digest.update(b"points")
        digest.update(np.ascontiguousarray(item.points, dtype="<f8").tobytes())
        if item.ground is not None:
            digest.update(json.dumps(item.ground.to_dict(), sort_keys=True).encode())
        key["reconstruction"] = asdict(params.reconstruction)
    else:
        digest.update(np.ascontiguousarray(item.vertices, dtype="<f8").tobytes())
        digest.update(np.ascontiguousarray(item.faces, dtype="<i8").tobytes())
    digest.update(json.dumps(key, sort_keys=True).encode())
    return digest.hexdigest()


def process_object(
    item: ObjectInput, params: PreprocessParams, *, name: str = "object"
) -> ObjectResult:
    """Surface (for a point cluster), repair, mass properties, object frame and both convex
    decompositions of one object."""
    import time

    start = time.perf_counter()
    surface_notes: list[str] = []
    if isinstance(item, ObjectPoints):
        rp = params.reconstruction
        try:
            mesh = pointcloud.reconstruct_surface(
                item.points,
                resolution=rp.surface_resolution,
                ground=item.ground,
                ground_band_m=0.6 * rp.ground_threshold_m,
                faces_target=rp.surface_faces,
            )
        except GeometryError as exc:
            raise GeometryError(f"{name}: {exc}") from None
        surface_notes.append(
            f"surface reconstructed from {plural(len(item.points), 'point')}"
            + (" and closed on the ground plane" if item.ground is not None else "")
        )
    else:
        mesh = item
    closed, method, notes = close_mesh(mesh, name=name, resolution=params.close_resolution)
    notes = surface_notes + notes
    moved, props = principal_frame(closed, params.density_kg_m3, name=name)
    props = MassProperties(**{**asdict(props), "method": method})
    coarse = decompose(moved, params.decomposition, level="coarse", name=name)
    fine = decompose(moved, params.decomposition, level="fine", name=name)
    return ObjectResult(moved, coarse, fine, props, notes, time.perf_counter() - start)


def _pack(result: ObjectResult) -> bytes:
    arrays: dict[str, np.ndarray] = {"mesh_v": result.mesh.vertices, "mesh_f": result.mesh.faces}
    for level, parts in (("convex", result.convex_parts), ("fine", result.fine_parts)):
        for index, part in enumerate(parts):
            arrays[f"{level}_{index:03d}_v"] = part.vertices
            arrays[f"{level}_{index:03d}_f"] = part.faces
    props = result.props
    info = {
        "props": {k: np.asarray(v).tolist() for k, v in asdict(props).items()},
        "notes": result.notes,
        "seconds": result.seconds,
        "parts": {"convex": len(result.convex_parts), "fine": len(result.fine_parts)},
    }
    arrays["info"] = np.frombuffer(json.dumps(info).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _unpack(data: bytes) -> ObjectResult:
    with np.load(io.BytesIO(data)) as arrays:
        info = json.loads(arrays["info"].tobytes().decode())

        def mesh(prefix: str) -> trimesh.Trimesh:
            return trimesh.Trimesh(arrays[f"{prefix}_v"], arrays[f"{prefix}_f"], process=False)

        parts = {
            level: [mesh(f"{level}_{i:03d}") for i in range(info["parts"][level])]
            for level in ("convex", "fine")
        }
        full = mesh("mesh")
    raw = info["props"]
    props = MassProperties(
        volume_m3=float(raw["volume_m3"]),
        mass_kg=float(raw["mass_kg"]),
        density_kg_m3=float(raw["density_kg_m3"]),
        center_of_mass_m=np.asarray(raw["center_of_mass_m"]),
        inertia_diagonal_kg_m2=np.asarray(raw["inertia_diagonal_kg_m2"]),
        scan_from_object=np.asarray(raw["scan_from_object"]),
        method=str(raw["method"]),
    )
    return ObjectResult(full, parts["convex"], parts["fine"], props, info["notes"], 0.0)


def _load_cached(path: Path) -> ObjectResult | None:
    """The cached result at ``path``, or None if there is none (or it is unreadable)."""
    if not path.is_file():
        return None
    try:
        return _unpack(path.read_bytes())
    except (OSError, ValueError, KeyError, json.JSONDecodeError):
        log.warning("%s: unreadable cache entry, recomputing", path)
        return None


def _compute_packed(job: tuple) -> tuple[str, bytes]:
    """Worker: process one object; returns its id and its packed result (see :func:`_pack`)."""
    object_id, name, item, params = job
    return object_id, _pack(process_object(item, params, name=name))


def default_cache_dir() -> Path:
    """``$STACKPLAN_CACHE`` if set, else ``~/.cache/stackplan``."""
    env = os.environ.get("STACKPLAN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "stackplan"


def _write_object(
    folder: Path,
    obj: InputObject,
    result: ObjectResult,
    *,
    input_sha256: str,
    params: PreprocessParams,
) -> None:
    decomposition = {
        "method": params.decomposition.decomposer,
        "convex": params.decomposition.describe("coarse"),
        "full": params.decomposition.describe("fine"),
        "parameters": params.decomposition.to_dict(),
    }
    write_object_folder(
        folder,
        object_id=obj.object_id,
        mesh=result.mesh,
        convex_parts=result.convex_parts,
        fine_parts=result.fine_parts,
        props=result.props,
        friction=params.friction,
        restitution=params.restitution,
        metadata={
            "source": obj.source,
            "input_sha256": input_sha256,
            "decomposition": decomposition,
            "notes": [*obj.notes, *result.notes],
            "stackplan_version": __version__,
        },
    )


def preprocess_scan(
    scan_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    params: PreprocessParams = PreprocessParams(),
    *,
    workers: int | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
    progress: PreprocessProgress | None = None,
) -> PreprocessResult:
    """Preprocess one scan, or a folder of single-object files, into an objects set at
    ``out_dir``.

    Parameters
    ----------
    scan_path : path-like
        A scene file: ``.obj`` (mesh or vertices only), ``.ply`` or ``.stl``
        (:func:`read_scene_input`); or a folder of such mesh files, one object each
        (:func:`read_folder_input`).
    out_dir : path-like
        The objects set's folder; replaced as a whole when the run succeeds.
    params : PreprocessParams
    workers : int or None
        Worker processes for the per-object stage; None or 0 = all cores, 1 = in this process.
        Workers are spawned (not forked), so a script calling this with several workers needs
        the usual ``if __name__ == "__main__":`` guard.
    cache_dir : path-like or None
        Where per-object results are cached (default :func:`default_cache_dir` / ``objects``).
    overwrite : bool
        Replace an existing, non-empty ``out_dir``.
    progress : callable or None
        Called with a :class:`PreprocessEvent` after each stage and each object.

    Returns
    -------
    PreprocessResult

    Raises
    ------
    InputFileError, GeometryError, ParameterError
        One-line messages naming the scan (or the folder's file) and the problem.
    """
    scan_path, out_dir = Path(scan_path), Path(out_dir)

    def report(stage: str, done: int, total: int, object_id: str | None = None) -> None:
        if progress is not None:
            progress(PreprocessEvent(stage, done, total, object_id))

    if scan_path.is_dir():
        found = read_folder_input(scan_path, params)
    else:
        found = read_scene_input(scan_path, params)
    # the input is checked before the output: a bad scan is reported whatever --out is
    if out_dir.exists() and not out_dir.is_dir():
        raise ParameterError(f"{out_dir}: exists and is not a folder; choose another --out")
    if out_dir.exists() and any(out_dir.iterdir()) and not overwrite:
        raise ParameterError(f"{out_dir}: exists and is not empty; pass --overwrite to replace it")
    report("read", 1, 1)
    report("split", 1, 1)
    for fragment in found.dropped:
        log.info(
            "%s: dropped piece %d (%s, %.3g m)",
            fragment.source or scan_path,
            fragment.index,
            fragment.reason,
            fragment.size_m,
        )
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "objects"
    results, reused = _process_objects(
        found.objects, params, workers=workers, cache=cache, report=report
    )
    ids = [obj.object_id for obj in found.objects]
    with atomic_directory(out_dir) as tmp:
        for obj in found.objects:
            digest, result = results[obj.object_id]
            _write_object(tmp / obj.object_id, obj, result, input_sha256=digest, params=params)
        write_manifest(
            tmp,
            ids,
            metadata={
                "source": found.source,
                "parameters": params.to_dict(),
                "ground": found.ground,
                "dropped": [fragment.to_dict() for fragment in found.dropped],
                "notes": found.notes,
                "stackplan_version": __version__,
                "libraries": library_versions(),
            },
        )
    report("write", 1, 1)
    return PreprocessResult(load_object_set(out_dir), tuple(found.dropped), reused)


def _process_objects(
    objects: Sequence[InputObject],
    params: PreprocessParams,
    *,
    workers: int | None,
    cache: Path,
    report: Callable[..., None],
) -> tuple[dict[str, tuple[str, ObjectResult]], tuple[str, ...]]:
    """:func:`process_object` on every object not in the cache, in ``workers`` processes.

    Returns each object's input hash and result by id, and the ids taken from the cache.
    """
    digests = {obj.object_id: object_hash(obj.item, params) for obj in objects}
    total = len(objects)
    results: dict[str, ObjectResult] = {}
    for obj in objects:
        cached = _load_cached(cache / f"{digests[obj.object_id]}.npz")
        if cached is not None:
            results[obj.object_id] = cached
    reused = tuple(obj.object_id for obj in objects if obj.object_id in results)
    todo = [
        (obj.object_id, obj.name, obj.item, params)
        for obj in objects
        if obj.object_id not in results
    ]
    report("objects", len(results), total)

    def finish(object_id: str, packed: bytes) -> None:
        atomic_write_bytes(cache / f"{digests[object_id]}.npz", packed)
        results[object_id] = _unpack(packed)
        report("objects", len(results), total, object_id)

    if not workers:
        workers = os.cpu_count() or 1
    if current_process().daemon:
        workers = 1  # a daemonic worker (e.g. of a multiprocessing.Pool) may not have children
    if workers <= 1 or len(todo) <= 1:
        for job in todo:
            finish(*_compute_packed(job))
    else:
        # spawn, not fork: CoACD's OpenMP runtime is not fork-safe once it has run in this
        # process (a forked worker hangs). Callers' scripts need the usual __main__ guard.
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(todo)), mp_context=get_context("spawn")
        )
        try:
            futures = [pool.submit(_compute_packed, job) for job in todo]
            for future in as_completed(futures):
                finish(*future.result())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return {key: (digests[key], results[key]) for key in digests}, reused


# ----------------------------------------------------------------------------- the demo


def demo_stones_path() -> Path:
    """The folder of demo stones shipped with the package (one ``.obj`` per stone, cm)."""
    return Path(str(resources.files("stackplan") / "data" / DEMO_STONES))


def demo_params() -> PreprocessParams:
    """The parameters :func:`demo_objects` uses (the defaults, in centimetres)."""
    return PreprocessParams(units="cm")


def demo_objects(
    cache_dir: str | os.PathLike[str] | None = None,
    *,
    progress: PreprocessProgress | None = None,
    workers: int | None = None,
) -> Path:
    """Preprocess the shipped demo stones once and return their objects-set folder.

    The set lives under ``cache_dir`` (default :func:`default_cache_dir`) in a folder named by
    the hash of the stones' files and of the parameters, so a second call returns at once.
    """
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder = demo_stones_path()
    params = demo_params()
    content = folder_sha256({path.name: sha256_file(path) for path in list_object_files(folder)})
    key = hashlib.sha256(
        (content + json.dumps(params.to_dict(), sort_keys=True)).encode()
    ).hexdigest()[:16]
    out = root / "demo" / key
    if (out / "objects.json").is_file():
        try:
            load_object_set(out)
            return out
        except StackplanError as exc:  # a damaged cache is rebuilt, never trusted
            log.warning("%s: damaged demo cache (%s); rebuilding", out, exc)
            shutil.rmtree(out, ignore_errors=True)
    preprocess_scan(
        folder,
        out,
        params,
        workers=workers,
        cache_dir=root / "objects",
        overwrite=True,
        progress=progress,
    )
    return out


__all__: Sequence[str] = (
    "DEMO_STONES",
    "InputObject",
    "ObjectPoints",
    "ObjectResult",
    "PipelineInput",
    "PreprocessEvent",
    "PreprocessParams",
    "PreprocessResult",
    "ReconstructionParams",
    "SceneObjects",
    "default_cache_dir",
    "demo_objects",
    "demo_stones_path",
    "object_hash",
    "preprocess_scan",
    "process_object",
    "read_folder_input",
    "read_scene_input",
    "split_scene",
)
