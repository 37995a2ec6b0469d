"""The results file: one JSON line per finished run, appended and fsynced as soon as it finishes.

A sweep never loses a finished run: the parent process appends each record with one ``write``
and ``fsync``\\ s it before anything else happens. A kill can at worst leave a torn last line;
:class:`ResultsWriter` cuts it off when the sweep resumes (that run simply runs again) and
:func:`read_results` ignores it with a warning. A malformed line anywhere else is corruption and
an error naming the line. The file is locked while a sweep writes it, so two sweeps cannot
interleave into one file.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from stackplan.errors import InputFileError

try:  # POSIX advisory locks; elsewhere the lock is skipped
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

#: Version of the record layout, written into every line as ``schema``.
RECORD_SCHEMA = 1

#: Record fields that may be missing (added to the layout later; their defaults apply).
_OPTIONAL = ("plan_file", "cpu_seconds", "extra")


@dataclass(frozen=True)
class RunRecord:
    """One finished run.

    Attributes
    ----------
    run_key : str
        Identifies the run within its sweep: planner label, canonical cell key, repeat.
    fingerprint : str
        Hash of everything that determines the run's result (planner, parameters, objects and
        their hashes, seeds, simulation and verification parameters). Resuming a sweep whose
        settings changed is refused instead of mixing results.
    sweep : str
    cell : dict
        The cell's parameters (``n_objects`` and every grid axis).
    repeat : int
    planner : str
        The planner's label in the sweep.
    planner_name : str
        The registered planner name.
    parameters : dict
        The planner parameters given (fixed ones and the cell's).
    base_seed, seed, verify_seed : int
        The sweep's base seed; the planner's and the verification's seeds derived from it.
    objects : list of str
        The subset of objects the planner was given.
    placed : list of str
        The tower from the ground up.
    count : int
        Number of objects in the tower.
    height_m : float
        Height of the planned tower.
    stands : bool
        Whether the whole tower stands in verification (every object dynamic, no noise).
    standing_rate : float or None
        Fraction of noisy verification trials that stood (None without noise trials).
    status : str
        Why the planner stopped.
    planning_seconds, verify_seconds, wall_seconds : float
        Time in the planner, in verification, and for the whole run in its worker.
    cpu_seconds : float or None
        CPU time of the worker for the whole run; less than ``wall_seconds`` when other work
        shares the cores (None in records written before it was recorded).
    version : str
        stackplan version that ran it.
    worker : str
        ``host:pid`` of the process that ran it.
    finished_at : str
        ISO 8601 UTC time the run finished.
    plan_file : str or None
        The run's plan file, relative to the results file's folder.
    extra : dict
        ``verify_failures``: for a tower that does not stand, each failing object and how it
        failed (``[{"object": id, "failure": "fell" | "tipped" | ...}]``).
    """

    run_key: str
    fingerprint: str
    sweep: str
    cell: Mapping[str, Any]
    repeat: int
    planner: str
    planner_name: str
    parameters: Mapping[str, Any]
    base_seed: int
    seed: int
    verify_seed: int
    objects: tuple[str, ...]
    placed: tuple[str, ...]
    count: int
    height_m: float
    stands: bool
    standing_rate: float | None
    status: str
    planning_seconds: float
    verify_seconds: float
    wall_seconds: float
    version: str
    worker: str
    finished_at: str
    plan_file: str | None = None
    cpu_seconds: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["objects"] = list(self.objects)
        data["placed"] = list(self.placed)
        return {"schema": RECORD_SCHEMA, **data}

    def to_line(self) -> str:
        """The record as one line of compact JSON, newline included."""
        return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "record") -> RunRecord:
        """Validate one record; problems raise :class:`InputFileError` naming ``source``."""
        if not isinstance(data, dict):
            raise InputFileError(f"{source}: a run record must be a JSON object")
        if data.get("schema") != RECORD_SCHEMA:
            raise InputFileError(
                f"{source}: unsupported record schema {data.get('schema')!r} "
                f"(expected {RECORD_SCHEMA})"
            )
        values = {}
        for f in fields(cls):
            if f.name not in data:
                if f.name in _OPTIONAL:
                    continue
                raise InputFileError(f"{source}: missing key {f.name!r}")
            values[f.name] = data[f.name]
        for key in ("objects", "placed"):
            if not isinstance(values[key], list):
                raise InputFileError(f"{source}: {key!r} must be a list")
            values[key] = tuple(str(v) for v in values[key])
        if not isinstance(values["cell"], dict):
            raise InputFileError(f"{source}: 'cell' must be an object")
        if not isinstance(values["stands"], bool):
            raise InputFileError(f"{source}: 'stands' must be true or false")
        try:
            values["count"] = int(values["count"])
            for key in ("height_m", "planning_seconds", "verify_seconds", "wall_seconds"):
                values[key] = float(values[key])
            for key in ("standing_rate", "cpu_seconds"):
                if values.get(key) is not None:
                    values[key] = float(values[key])
        except (TypeError, ValueError):
            raise InputFileError(f"{source}: count, heights and times must be numbers") from None
        if values["count"] != len(values["placed"]) or not math.isfinite(values["height_m"]):
            raise InputFileError(f"{source}: count does not match 'placed' or height is not finite")
        return cls(**values)


def _parse_lines(data: bytes, path: Path) -> tuple[list[RunRecord], int]:
    """Records of a results file's bytes and the length of the intact part.

    The last line may be torn (no newline and not valid JSON): it is left out of the intact
    length. A bad line elsewhere raises :class:`InputFileError` naming its number.
    """
    records: list[RunRecord] = []
    offset = 0
    lines = data.split(b"\n")
    for number, raw in enumerate(lines, start=1):
        is_last = number == len(lines)
        if is_last and not raw:
            break  # the file ends with a newline
        try:
            text = raw.decode("utf-8")
            record = RunRecord.from_dict(json.loads(text), source=f"{path}:{number}")
        except (UnicodeDecodeError, json.JSONDecodeError, InputFileError) as exc:
            if is_last:  # a write cut short by a kill; that run will run again
                log.warning("%s:%d: ignoring a torn last line (%d bytes)", path, number, len(raw))
                return records, offset
            if isinstance(exc, InputFileError):
                raise
            raise InputFileError(f"{path}:{number}: malformed results line ({exc})") from None
        records.append(record)
        offset += len(raw) + (0 if is_last else 1)
    return records, offset


def read_results(path: str | os.PathLike[str]) -> list[RunRecord]:
    """Read a results file (read-only; a torn last line is ignored with a warning)."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: results file not found")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read the results file ({exc})") from None
    records, _ = _parse_lines(data, path)
    return records


class ResultsWriter:
    """Appends records to a results file, locked against a second writer.

    On opening, a torn last line is cut off and a final line without its newline gets one, so
    every append starts on a fresh line; ``truncate=True`` empties the file instead (under the
    lock, so a sweep still writing it is never cut short). Use as a context manager.
    """

    def __init__(self, path: str | os.PathLike[str], *, truncate: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        created = not self.path.exists()
        self._handle = open(self.path, "a+b")  # closed in close()
        try:
            self._lock()
            if truncate:
                self._handle.truncate(0)
            if created:
                _fsync_folder(self.path.parent)
            self._handle.seek(0)
            data = self._handle.read()
            self.records, intact = _parse_lines(data, self.path)
            if intact < len(data):
                self._handle.truncate(intact)
            if intact and not data[:intact].endswith(b"\n"):
                self._handle.write(b"\n")
            self._handle.flush()
            os.fsync(self._handle.fileno())
        except BaseException:
            self._handle.close()
            raise

    def _lock(self) -> None:
        if fcntl is None:  # pragma: no cover
            return
        try:
            fcntl.flock(self._handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputFileError(
                f"{self.path}: another sweep is writing this results file"
            ) from None

    def append(self, record: RunRecord) -> None:
        """Append one record and force it to disk before returning."""
        self._handle.write(record.to_line().encode("utf-8"))
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self.records.append(record)

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def iter_records_by_key(records: list[RunRecord]) -> Iterator[tuple[str, RunRecord]]:
    """``(run_key, record)`` pairs, keeping the first record of a key and warning on the rest."""
    seen: set[str] = set()
    for record in records:
        if record.run_key in seen:
            log.warning("duplicate record of run %s ignored", record.run_key)
            continue
        seen.add(record.run_key)
        yield record.run_key, record
