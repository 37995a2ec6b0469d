"""Reading scene files: meshes (``.obj`` with faces, ``.ply``, ``.stl``) and bare point clouds
(``.obj`` with only ``v`` lines, or a ``.ply`` without faces).

The ``.obj`` reader is our own, strict and vectorised: ``v`` and ``f`` records (polygons are fan
triangulated; ``v/vt/vn`` forms and negative indices are allowed), every other record ignored.
Any malformed content raises :class:`~stackplan.errors.InputFileError` naming the file and the
line. ``.ply`` and ``.stl`` go through trimesh; its failures are reported the same way.
Coordinates are scaled to metres by ``units``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from stackplan.errors import GeometryError, InputFileError, ParameterError
from stackplan.text import plural

UNIT_SCALE: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MESH_SUFFIXES = (".obj", ".ply", ".stl")


@dataclass(frozen=True)
class Scan:
    """What a scene file holds, in metres.

    Attributes
    ----------
    path : Path
        The file read.
    vertices : (n, 3) float
        Vertex (or point) coordinates, metres.
    faces : (m, 3) int or None
        Triangles, or None for a bare point cloud.
    """

    path: Path
    vertices: np.ndarray
    faces: np.ndarray | None

    @property
    def is_point_cloud(self) -> bool:
        return self.faces is None

    def mesh(self) -> trimesh.Trimesh:
        """The scene as one mesh (only for a mesh scan)."""
        if self.faces is None:
            raise GeometryError(f"{self.path}: the scan is a point cloud, not a mesh")
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def _first_bad_vertex(rows: list[str], lines: list[int], path: Path) -> InputFileError:
    for row, line in zip(rows, lines, strict=True):
        parts = row.split()
        try:
            if len(parts) < 3:
                raise ValueError
            [float(p) for p in parts[:3]]
        except ValueError:
            return InputFileError(
                f"{path}: line {line}: a vertex needs three numbers, got {row.strip()!r:.60}"
            )
    return InputFileError(f"{path}: malformed vertex records")  # pragma: no cover


def _parse_float_rows(rows: list[str], path: Path, lines: list[int]) -> np.ndarray:
    try:
        values = np.array([row.split()[:3] for row in rows], dtype=float)
    except ValueError:
        raise _first_bad_vertex(rows, lines, path) from None
    if values.ndim != 2 or values.shape[1] != 3:
        raise _first_bad_vertex(rows, lines, path)
    return values


def _fast_triangles(face_rows: list[tuple[int, list[str]]], count: int) -> np.ndarray | None:
    """Triangles of plain ``f a b c`` records with positive in-range indices, or None when any
    record needs the general (and checking) path."""
    if not face_rows:
        return np.zeros((0, 3), dtype=np.int64)
    try:
        faces = np.array([fields for _, fields in face_rows], dtype=np.int64)
    except (ValueError, OverflowError):
        return None
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 1 or faces.max() > count:
        return None
    return faces - 1


def parse_obj_text(
    text: str, path: str | os.PathLike[str] = "<obj>"
) -> tuple[np.ndarray, np.ndarray]:
    """Parse Wavefront OBJ text into vertices and triangles.

    Parameters
    ----------
    text : str
        The file's content.
    path : path-like
        Named in error messages.

    Returns
    -------
    vertices : (n, 3) float
    faces : (m, 3) int
        Zero-based triangle indices; (0, 3) for a vertices-only file.

    Raises
    ------
    InputFileError
        On a malformed ``v`` or ``f`` record or a face index out of range.
    """
    path = Path(path)
    vertex_rows: list[str] = []
    vertex_lines: list[int] = []
    face_rows: list[tuple[int, list[str]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line[0] == "#":
            continue
        head, _, rest = line.partition(" ")
        if head == "v":
            vertex_rows.append(rest)
            vertex_lines.append(number)
        elif head == "f":
            face_rows.append((number, rest.split()))
        # vt, vn, g, o, s, l, usemtl, mtllib and unknown records are ignored
    if vertex_rows:
        vertices = _parse_float_rows(vertex_rows, path, vertex_lines)
    else:
        vertices = np.zeros((0, 3))
    count = len(vertices)
    faces = _fast_triangles(face_rows, count)
    if faces is not None:
        return vertices, faces
    triangles: list[list[int]] = []
    for number, fields in face_rows:
        if len(fields) < 3:
            raise InputFileError(f"{path}: line {number}: a face needs at least three vertices")
        indices = []
        for item in fields:
            head = item.split("/", 1)[0]
            try:
                index = int(head)
            except ValueError:
                raise InputFileError(
                    f"{path}: line {number}: bad face vertex {item!r:.30}"
                ) from None
            if index > 0:
                index -= 1
            elif index < 0:
                index += count
            else:
                raise InputFileError(f"{path}: line {number}: face index 0 (OBJ counts from 1)")
            if not 0 <= index < count:
                raise InputFileError(
                    f"{path}: line {number}: face index {head} out of range (1..{count})"
                )
            indices.append(index)
        for k in range(1, len(indices) - 1):
            triangles.append([indices[0], indices[k], indices[k + 1]])
    faces = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def _load_with_trimesh(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as exc:  # third-party parser: any failure means "not a readable mesh"
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputFileError(f"{path}: not a readable mesh ({message:.80})") from None
    if isinstance(loaded, trimesh.Scene):
        geometries = list(loaded.dump()) if loaded.geometry else []
        meshes = [g for g in geometries if isinstance(g, trimesh.Trimesh)]
        clouds = [g for g in geometries if isinstance(g, trimesh.PointCloud)]
        if meshes:
            loaded = trimesh.util.concatenate(meshes)
        elif clouds:
            loaded = trimesh.PointCloud(np.concatenate([c.vertices for c in clouds]))
        else:
            raise InputFileError(f"{path}: not a readable mesh (no faces or points found)")
    if isinstance(loaded, trimesh.Trimesh):
        faces = np.asarray(loaded.faces, dtype=np.int64)
        return np.asarray(loaded.vertices, dtype=float), faces if len(faces) else None
    if isinstance(loaded, trimesh.PointCloud):
        return np.asarray(loaded.vertices, dtype=float), None
    raise InputFileError(f"{path}: not a mesh or point cloud ({type(loaded).__name__})")


def read_scan(path: str | os.PathLike[str], *, units: str = "m") -> Scan:
    """Read a scene file into a :class:`Scan` in metres.

    Parameters
    ----------
    path : path-like
        ``.obj``, ``.ply`` or ``.stl``.
    units : {"m", "cm", "mm"}
        Unit of the file's coordinates.

    Raises
    ------
    InputFileError
        Missing, unreadable, malformed or empty file.
    GeometryError
        NaN or infinite coordinates.
    """
    path = Path(path)
    if units not in UNIT_SCALE:
        raise ParameterError(f"units must be one of {', '.join(UNIT_SCALE)}, got {units!r}")
    if not path.exists():
        raise InputFileError(f"{path}: scan file not found")
    if path.is_dir():
        raise InputFileError(f"{path}: is a folder, expected a scan file")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputFileError(
            f"{path}: unsupported scan format {suffix or '(none)'!r}; use .obj, .ply or .stl"
        )
    if path.stat().st_size == 0:
        raise InputFileError(f"{path}: the scan file is empty")
    if suffix == ".obj":
        try:
            text = path.read_text(encoding="utf-8", errors="strict")
        except UnicodeDecodeError:
            raise InputFileError(f"{path}: not a text OBJ file (undecodable bytes)") from None
        except OSError as exc:
            raise InputFileError(f"{path}: cannot read ({exc.strerror})") from None
        vertices, faces = parse_obj_text(text, path)
        faces_or_none: np.ndarray | None = faces if len(faces) else None
    else:
        vertices, faces_or_none = _load_with_trimesh(path)
    if len(vertices) == 0:
        raise InputFileError(f"{path}: the scan holds no vertices")
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(vertices), axis=1)))
        vertices_text = plural(bad, "vertex", "vertices")
        raise GeometryError(f"{path}: {vertices_text} with NaN or infinite coordinates")
    vertices = vertices * UNIT_SCALE[units]
    return Scan(path=path, vertices=vertices, faces=faces_or_none)


def obj_text(
    vertices: np.ndarray, faces: np.ndarray | None = None, *, comments: tuple[str, ...] = ()
) -> str:
    """OBJ text of vertices and (optional) triangles; a point cloud has only ``v`` lines.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int or None
        Zero-based.
    comments : tuple of str
        Written as ``#`` lines at the top (generator, seed, parameters).
    """
    lines = [f"# {line}" for line in comments] or ["# stackplan scene"]
    vertices = np.asarray(vertices, dtype=float)
    lines.append("\n".join(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices.tolist()))
    if faces is not None and len(faces):
        rows = (np.asarray(faces, dtype=np.int64) + 1).tolist()
        lines.append("\n".join(f"f {a} {b} {c}" for a, b, c in rows))
    return "\n".join(lines) + "\n"


def ply_bytes(
    vertices: np.ndarray, faces: np.ndarray | None = None, *, comments: tuple[str, ...] = ()
) -> bytes:
    """Binary little-endian PLY of vertices (double) and optional triangles.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int or None
    comments : tuple of str
        Written as ``comment`` lines in the header.
    """
    vertices = np.ascontiguousarray(vertices, dtype="<f8")
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {line}" for line in comments]
    header += [f"element vertex {len(vertices)}"]
    header += [f"property double {axis}" for axis in "xyz"]
    body = vertices.tobytes()
    if faces is not None and len(faces):
        table = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
        table["n"] = 3
        table["v"] = faces
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
        body += table.tobytes()
    header.append("end_header")
    return ("\n".join(header) + "\n").encode("ascii") + body
