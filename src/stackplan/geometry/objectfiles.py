"""Reading a folder of single-object mesh files (one stone per file, as datasets ship them).

Each ``.obj``, ``.ply`` or ``.stl`` file directly in the folder is one object, its id the file's
stem, in the order of the file names. A file whose mesh has several connected components keeps
the largest (by bounding-box volume) and reports the others as dropped fragments; no ground is
looked for. Other files (a README, a licence) and sub-folders are skipped.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from stackplan.errors import InputFileError
from stackplan.fileio import sha256_file
from stackplan.geometry.scanio import MESH_SUFFIXES, read_scan
from stackplan.geometry.split import Fragment, split_components

#: What a file's stem must look like to name an object (a folder name and a URDF robot name).
OBJECT_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")

#: Why the smaller components of a single-object file are dropped.
NOT_LARGEST = "not the largest component of its file"


@dataclass(frozen=True)
class ObjectFile:
    """One single-object file, read.

    Attributes
    ----------
    path : Path
    object_id : str
        The file's stem.
    sha256 : str
        Hex SHA-256 of the file's bytes.
    mesh : trimesh.Trimesh
        The file's largest connected component, metres (perhaps still open).
    dropped : tuple of Fragment
        The other components, if any (``reason`` :data:`NOT_LARGEST`).
    """

    path: Path
    object_id: str
    sha256: str
    mesh: trimesh.Trimesh
    dropped: tuple[Fragment, ...]


def list_object_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The mesh files directly in ``folder``, sorted by name (hidden files skipped).

    Raises
    ------
    InputFileError
        The folder is missing or empty, holds no mesh file, or two files would give one id
        (``a.obj`` and ``a.ply``) or a file's stem cannot be an object id.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputFileError(f"{folder}: folder not found")
    try:
        entries = sorted(p for p in folder.iterdir() if not p.name.startswith("."))
    except OSError as exc:
        raise InputFileError(f"{folder}: cannot list the folder ({exc.strerror})") from None
    if not entries:
        raise InputFileError(f"{folder}: the folder is empty")
    files = [p for p in entries if p.is_file() and p.suffix.lower() in MESH_SUFFIXES]
    if not files:
        raise InputFileError(
            f"{folder}: no .obj, .ply or .stl files in the folder ({len(entries)} other entries)"
        )
    seen: dict[str, Path] = {}
    for path in files:
        if not OBJECT_ID_PATTERN.fullmatch(path.stem):
            raise InputFileError(
                f"{path}: {path.stem!r} cannot name an object; use letters, digits, '.', '_' "
                "and '-' (starting with a letter or digit)"
            )
        if path.stem in seen:
            raise InputFileError(
                f"{folder}: {seen[path.stem].name} and {path.name} would both be object "
                f"{path.stem!r}"
            )
        seen[path.stem] = path
    return files


def folder_sha256(files: Mapping[str, str]) -> str:
    """Hex SHA-256 of a folder's content, from each file's name and hex SHA-256 (in name
    order)."""
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(f"{name}\t{files[name]}\n".encode())
    return digest.hexdigest()


def _box_volume(part: trimesh.Trimesh) -> float:
    return float(np.prod(part.extents))


def read_object_file(path: str | os.PathLike[str], *, units: str = "m") -> ObjectFile:
    """Read one single-object mesh file and keep its largest connected component.

    Raises
    ------
    InputFileError
        Unreadable, malformed or empty file, or a bare point cloud.
    GeometryError
        NaN or infinite coordinates (raised by :func:`read_scan`).
    """
    path = Path(path)
    scan = read_scan(path, units=units)
    if scan.is_point_cloud:
        raise InputFileError(
            f"{path}: holds points but no faces; a folder takes one mesh per file "
            "(preprocess a point cloud as a scene file)"
        )
    components = split_components(scan.mesh())
    keep = max(range(len(components)), key=lambda i: (_box_volume(components[i]), -i))
    dropped = tuple(
        Fragment(
            index,
            NOT_LARGEST,
            float(np.max(part.extents)),
            part.vertices.mean(axis=0),
            len(part.vertices),
            source=str(path),
        )
        for index, part in enumerate(components)
        if index != keep
    )
    return ObjectFile(path, path.stem, sha256_file(path), components[keep], dropped)


__all__: Sequence[str] = (
    "NOT_LARGEST",
    "OBJECT_ID_PATTERN",
    "ObjectFile",
    "folder_sha256",
    "list_object_files",
    "read_object_file",
)
