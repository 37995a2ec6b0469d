"""Running a sweep: expand the configuration into runs, skip the finished ones, run the rest.

:func:`plan_runs` turns a :class:`~stackplan.experiments.config.SweepConfig` and its objects set
into :class:`RunTask`\\ s, each with its subset and seeds drawn by
:func:`~stackplan.experiments.seeding.draw_run`. :func:`run_sweep` opens the results file,
checks the finished runs against the tasks (same run key and same fingerprint: skipped; same key
but other settings: refused), and hands the rest to an executor. :func:`execute_run` is what a
worker runs: plan with :func:`stackplan.planning.api.run_planner`, judge the tower with
:func:`stackplan.verify.verify_plan`, return a :class:`RunRecord` (and the plan) as data.
Failures come back as data too, so one bad run does not lose the others.

Runs are ordered repeat by repeat, so a sweep stopped half-way has every cell half done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from stackplan import __version__
from stackplan.assets.objectdef import ObjectSet, load_object_set
from stackplan.errors import ConfigError, InputFileError, ParameterError, StackplanError
from stackplan.experiments.config import DEMO_OBJECTS, N_OBJECTS, PlannerEntry, SweepConfig
from stackplan.experiments.executors import Executor, PoolExecutor
from stackplan.experiments.results import ResultsWriter, RunRecord, iter_records_by_key
from stackplan.experiments.seeding import canonical_key, draw_run
from stackplan.fileio import atomic_write_json
from stackplan.physics.world import SimParams
from stackplan.text import plural

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable, no open resources).

    Attributes
    ----------
    run_key : str
        ``planner/cell/repeat``; unique within a sweep.
    fingerprint : str
        Hash of every input that determines the result.
    objects_root : str
        The objects folder; a worker loads it once and checks ``manifest_sha256``.
    object_ids : tuple of str
        This run's subset.
    simulation : SimParams
    verify : BuildParams
    """

    run_key: str
    fingerprint: str
    sweep: str
    cell: dict[str, Any]
    repeat: int
    planner: str
    planner_name: str
    parameters: dict[str, Any]
    base_seed: int
    seed: int
    verify_seed: int
    objects_root: str
    manifest_sha256: str
    object_ids: tuple[str, ...]
    simulation: SimParams
    verify: Any
    plan_file: str | None = None


@dataclass(frozen=True)
class RunError:
    """A run that failed, as data: which run, what was raised, and where."""

    run_key: str
    kind: str
    message: str
    traceback: str
    user_error: bool


@dataclass(frozen=True)
class RunOutcome:
    """What a worker returns: a record and the plan, or an error."""

    run_key: str
    record: RunRecord | None = None
    plan: dict[str, Any] | None = None
    error: RunError | None = None


@dataclass(frozen=True)
class SweepProgress:
    """Counts reported to the progress callback whenever a run starts or finishes."""

    total: int
    skipped: int
    done: int
    running: int
    failed: int

    @property
    def left(self) -> int:
        """Runs of this session not finished yet (running or queued)."""
        return self.total - self.skipped - self.done - self.failed


@dataclass(frozen=True)
class SweepSummary:
    """How a sweep went."""

    results_path: Path
    total: int
    skipped: int
    ran: int
    failures: tuple[RunError, ...]
    wall_seconds: float
    executor: str
    slots: int
    records: tuple[RunRecord, ...] = field(repr=False, default=())

    @property
    def complete(self) -> bool:
        return self.skipped + self.ran == self.total


SweepProgressCallback = Callable[[SweepProgress], None]


# ---------------------------------------------------------------------------------------------
# expanding a sweep into runs


def resolve_objects(config: SweepConfig) -> ObjectSet:
    """Load the sweep's objects set (``"demo"``: the built-in demo stones, preprocessed once)."""
    if config.objects == DEMO_OBJECTS:
        from stackplan.preprocess import demo_objects

        return load_object_set(demo_objects())
    return load_object_set(config.objects)


def run_key(planner: str, cell: dict[str, Any], repeat: int) -> str:
    """``planner/{"cell":...}/repeat``: the name of a run within its sweep."""
    return f"{planner}/{canonical_key(cell)}/{repeat}"


def _fingerprint(values: dict[str, Any]) -> str:
    text = json.dumps(values, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("_") or "_"


def plan_file_name(planner: str, cell: dict[str, Any], repeat: int) -> str:
    """Where a run's plan goes, relative to the plans folder: ``planner/k=v_k=v/rNN.json``."""
    cell_part = "_".join(f"{k}={cell[k]}" for k in sorted(cell))
    return f"{_slug(planner)}/{_slug(cell_part)}/r{repeat:03d}.json"


def resolved_keys(entry: PlannerEntry, cell: dict[str, Any], config: SweepConfig) -> dict[str, Any]:
    """A run's fingerprint keys for what its planner resolves: ``resolved``, every parameter
    the planner of ``entry`` runs with in ``cell``, defaults included, so that a changed
    default is a changed run."""
    from stackplan.planning.registry import make_planner

    parameters = {**entry.parameters, **{k: v for k, v in cell.items() if k != N_OBJECTS}}
    planner = make_planner(entry.name, parameters, simulation=config.simulation)
    return {"resolved": dict(planner.parameters())}


def check_planners(config: SweepConfig) -> None:
    """Build every planner with every cell's parameters once, so a typo fails before any run."""
    for index, entry in enumerate(config.planners):
        for cell in config.cells():
            try:
                resolved_keys(entry, cell, config)
            except ParameterError as exc:
                raise ConfigError(
                    f"{config.source}: planners[{index}] ({entry.label}): {exc}"
                ) from None


def plan_runs(
    config: SweepConfig, object_set: ObjectSet, *, plans_folder: str | None = None
) -> list[RunTask]:
    """Every run of the sweep, repeat by repeat, then cell by cell, then planner by planner.

    Parameters
    ----------
    plans_folder : str, optional
        Relative name of the folder (beside the results file) that plan files go to; None saves
        no plans.
    """
    verify = config.verify_params()
    ids = object_set.ids
    object_hashes = {obj.id: obj.sha256 for obj in object_set}
    tasks = []
    cells = []
    for cell in config.cells():
        cell = dict(cell)
        if cell[N_OBJECTS] is None:
            cell[N_OBJECTS] = len(ids)
        if cell[N_OBJECTS] > len(ids):
            raise ConfigError(
                f"{config.source}: n_objects = {cell[N_OBJECTS]} but {object_set.root} holds "
                f"only {plural(len(ids), 'object')}; use a larger set (--objects DIR, made with "
                "`stackplan rocks` and `stackplan preprocess`)"
            )
        cells.append(cell)
    resolved = {
        (entry.label, canonical_key(cell)): resolved_keys(entry, cell, config)
        for entry in config.planners
        for cell in cells
    }
    for repeat in range(config.repeats):
        for cell in cells:
            draw = draw_run(config.base_seed, cell, repeat, ids, cell[N_OBJECTS])
            for entry in config.planners:
                parameters = {
                    **entry.parameters,
                    **{k: v for k, v in cell.items() if k != N_OBJECTS},
                }
                simulation = dataclasses.asdict(config.simulation)
                fingerprint = _fingerprint(
                    {
                        "planner": entry.name,
                        "parameters": parameters,
                        # the defaults too: a changed default is a changed run
                        **resolved[(entry.label, canonical_key(cell))],
                        "cell": cell,
                        "repeat": repeat,
                        "base_seed": config.base_seed,
                        "seed": draw.seed,
                        "verify_seed": draw.verify_seed,
                        "manifest_sha256": object_set.manifest_sha256,
                        "objects": {i: object_hashes[i] for i in draw.object_ids},
                        "simulation": simulation,
                        "verify": dataclasses.asdict(verify),
                    }
                )
                tasks.append(
                    RunTask(
                        run_key=run_key(entry.label, cell, repeat),
                        fingerprint=fingerprint,
                        sweep=config.name,
                        cell=cell,
                        repeat=repeat,
                        planner=entry.label,
                        planner_name=entry.name,
                        parameters=parameters,
                        base_seed=config.base_seed,
                        seed=draw.seed,
                        verify_seed=draw.verify_seed,
                        objects_root=str(object_set.root),
                        manifest_sha256=object_set.manifest_sha256,
                        object_ids=draw.object_ids,
                        simulation=config.simulation,
                        verify=verify,
                        plan_file=(
                            f"{plans_folder}/{plan_file_name(entry.label, cell, repeat)}"
                            if plans_folder
                            else None
                        ),
                    )
                )
    return tasks


# ---------------------------------------------------------------------------------------------
# one run, in a worker

_OBJECT_SETS: dict[str, ObjectSet] = {}


def _worker_objects(root: str, manifest_sha256: str) -> ObjectSet:
    """The objects set, loaded once per worker process and checked against the sweep's hash."""
    object_set = _OBJECT_SETS.get(root)
    if object_set is None or object_set.manifest_sha256 != manifest_sha256:
        object_set = load_object_set(root)
        _OBJECT_SETS[root] = object_set
    if object_set.manifest_sha256 != manifest_sha256:
        raise InputFileError(f"{root}: the objects set changed since the sweep started")
    return object_set


def execute_run(task: RunTask) -> RunOutcome:
    """Plan and verify one run; never raises for a failed run (the error comes back as data)."""
    try:
        from stackplan.planfile import resolve_plan_objects
        from stackplan.planning.api import run_planner
        from stackplan.verify import verify_plan

        started = time.perf_counter()
        cpu_started = time.process_time()
        object_set = _worker_objects(task.objects_root, task.manifest_sha256)
        plan = run_planner(
            object_set,
            planner=task.planner_name,
            parameters=task.parameters,
            seed=task.seed,
            object_ids=task.object_ids,
            simulation=task.simulation,
        )
        verify_started = time.perf_counter()
        report = verify_plan(
            plan, resolve_plan_objects(plan, object_set), task.verify, rng=task.verify_seed
        )
        finished = time.perf_counter()
        record = RunRecord(
            run_key=task.run_key,
            fingerprint=task.fingerprint,
            sweep=task.sweep,
            cell=task.cell,
            repeat=task.repeat,
            planner=task.planner,
            planner_name=task.planner_name,
            parameters=task.parameters,
            base_seed=task.base_seed,
            seed=task.seed,
            verify_seed=task.verify_seed,
            objects=task.object_ids,
            placed=plan.object_ids,
            count=plan.count,
            height_m=float(plan.height_m),
            stands=bool(report.stands),
            standing_rate=report.standing_rate,
            status=plan.status.value,
            planning_seconds=float(plan.planning_seconds),
            verify_seconds=finished - verify_started,
            wall_seconds=finished - started,
            version=__version__,
            worker=f"{socket.gethostname()}:{os.getpid()}",
            finished_at=datetime.now(UTC).isoformat(timespec="seconds"),
            plan_file=task.plan_file,
            cpu_seconds=time.process_time() - cpu_started,
            extra={
                "verify_failures": [
                    {"object": m.object_id, "failure": m.failure} for m in report.failures
                ],
                # objects that stand from the bottom up, below the first that fails
                "standing_count": next(
                    (m.index for m in report.objects if m.failure is not None), report.count
                ),
            },
        )
        return RunOutcome(
            run_key=task.run_key,
            record=record,
            plan=plan.to_dict() if task.plan_file else None,
        )
    except Exception as exc:
        return RunOutcome(
            run_key=task.run_key,
            error=RunError(
                run_key=task.run_key,
                kind=type(exc).__name__,
                message=str(exc),
                traceback=traceback.format_exc(),
                user_error=isinstance(exc, StackplanError),
            ),
        )


# ---------------------------------------------------------------------------------------------
# the sweep


def finished_runs(tasks: Sequence[RunTask], records: Sequence[RunRecord], path: Path) -> set[str]:
    """Run keys already finished with the same settings; a changed run is an error."""
    by_key = dict(iter_records_by_key(list(records)))
    finished = set()
    for task in tasks:
        record = by_key.get(task.run_key)
        if record is None:
            continue
        if record.fingerprint != task.fingerprint:
            changed = [
                name
                for name, old, new in (
                    ("base_seed", record.base_seed, task.base_seed),
                    ("planner", record.planner_name, task.planner_name),
                    ("parameters", dict(record.parameters), task.parameters),
                    ("objects", tuple(record.objects), task.object_ids),
                    ("seed", record.seed, task.seed),
                )
                if old != new
            ]
            what = (
                ", ".join(changed)
                if changed
                else "objects set, simulation, verify settings or the planner's defaults"
            )
            raise ConfigError(
                f"{path}: run {task.run_key} was recorded with other settings ({what}); "
                "pass --overwrite to start over or choose another results file"
            )
        finished.add(task.run_key)
    unknown = len(by_key) - len(finished)
    if unknown:
        log.info("%s: %d recorded runs are not part of this sweep; kept", path, unknown)
    return finished


def default_results_path(config: SweepConfig) -> Path:
    """``results/<sweep name>.jsonl`` in the working folder."""
    return Path("results") / f"{config.name}.jsonl"


def plans_folder_name(results_path: Path) -> str:
    """Plans go beside the results file: ``fig3.jsonl`` -> ``fig3.plans/``."""
    return f"{results_path.stem}.plans"


def run_sweep(
    config: SweepConfig,
    *,
    results_path: str | Path | None = None,
    executor: Executor | None = None,
    save_plans: bool = True,
    overwrite: bool = False,
    keep_going: bool = False,
    progress: SweepProgressCallback | None = None,
) -> SweepSummary:
    """Run every run of ``config`` not finished yet; append each record as it finishes.

    Parameters
    ----------
    results_path : path, optional
        JSON lines file (default :func:`default_results_path`); plans go to a folder beside it.
    executor : Executor, optional
        Default: a :class:`~stackplan.experiments.executors.PoolExecutor`, one worker per core.
    save_plans : bool
        Write each run's plan file (``<results stem>.plans/planner/cell/rNNN.json``).
    overwrite : bool
        Empty the results file (and drop its plans) instead of resuming it.
    keep_going : bool
        Carry on after a failed run (it is reported and runs again next time); by default the
        sweep stops at the first failure, keeping every finished run.
    progress : callable, optional
        Called with a :class:`SweepProgress` whenever a run starts or finishes.

    Raises
    ------
    StackplanError
        A failed run's own error (without ``keep_going``), a bad config, a changed run.
    """
    started = time.perf_counter()
    path = Path(results_path) if results_path is not None else default_results_path(config)
    object_set = resolve_objects(config)
    check_planners(config)
    plans_folder = plans_folder_name(path) if save_plans else None
    tasks = plan_runs(config, object_set, plans_folder=plans_folder)
    executor = executor if executor is not None else PoolExecutor()

    with ResultsWriter(path, truncate=overwrite) as writer:
        if overwrite:
            shutil.rmtree(path.parent / plans_folder_name(path), ignore_errors=True)
        finished = finished_runs(tasks, writer.records, path)
        pending = [t for t in tasks if t.run_key not in finished]
        log.info(
            "%s: %d runs, %d finished before, %d to run on %s",
            config.name,
            len(tasks),
            len(finished),
            len(pending),
            executor.name,
        )
        counts = {"done": 0, "running": 0, "failed": 0}
        failures: list[RunError] = []

        def report() -> None:
            if progress is not None:
                progress(SweepProgress(total=len(tasks), skipped=len(finished), **counts))

        def on_submit(task: RunTask) -> None:
            counts["running"] += 1
            report()

        report()
        slots = 0
        if pending:
            with executor:
                slots = executor.slots
                inner = {t.parameters.get("workers", 1) for t in pending}
                if slots > 1 and inner != {1}:
                    log.warning(
                        "planner parameter workers=%s inside %d sweep workers: each run starts "
                        "its own processes, more than the cores; prefer workers = 1 in sweeps",
                        ",".join(map(str, sorted(inner, key=str))),
                        slots,
                    )
                for task, outcome in executor.map_unordered(
                    execute_run, pending, on_submit=on_submit
                ):
                    counts["running"] -= 1
                    if outcome.error is not None:
                        counts["failed"] += 1
                        failures.append(outcome.error)
                        log.error(
                            "run %s failed: %s: %s\n%s",
                            task.run_key,
                            outcome.error.kind,
                            outcome.error.message,
                            outcome.error.traceback,
                        )
                        report()
                        if not keep_going:
                            _raise_failure(outcome.error)
                        continue
                    if outcome.plan is not None and task.plan_file:
                        atomic_write_json(path.parent / task.plan_file, outcome.plan)
                    writer.append(outcome.record)
                    counts["done"] += 1
                    report()
        keys = {t.run_key for t in tasks}
        records = tuple(r for k, r in iter_records_by_key(writer.records) if k in keys)

    return SweepSummary(
        results_path=path,
        total=len(tasks),
        skipped=len(finished),
        ran=counts["done"],
        failures=tuple(failures),
        wall_seconds=time.perf_counter() - started,
        executor=executor.name,
        slots=slots,
        records=records,
    )


def _raise_failure(error: RunError) -> None:
    message = (
        f"run {error.run_key} failed ({error.kind}: {error.message}); finished runs are saved, "
        "fix the cause and run the same command again to resume (or pass --keep-going)"
    )
    message = message.replace("\n", " ")
    if error.user_error:
        raise StackplanError(message)
    raise RunFailedError(message)


class RunFailedError(StackplanError):
    """A run raised an unexpected exception (a bug); its traceback is in the log."""

    exit_code = 1
