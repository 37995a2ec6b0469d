"""Evaluating the paper's candidates in several processes, with the serial run's results.

The paper's search (:mod:`stackplan.planning.paper`) tests ``n_samples`` poses of every
remaining object per layer. One object's candidates are one task (:class:`ObjectTask`): the
stack, the object and the orientations already drawn. The search hands the evaluators its
function that evaluates a task (:data:`EvaluateObject`, the paper's
:func:`~stackplan.planning.paper.evaluate_object`); it runs in an emptied world, so its result
depends on the task alone, not on the process that runs it or on what that process evaluated
before. The orientations are drawn in the parent, in the serial loop's order, before any task
runs. Together these make a
parallel layer give exactly the serial layer's trials, bit for bit, whatever the scheduling.

Tasks are per object, not per candidate: the candidates of one object share one world in turn,
and the engine keeps bookkeeping (the order of its contact manifolds) that a restored state
does not undo, so splitting an object's candidates across worlds would change their results.

- :class:`SerialEvaluator` evaluates tasks in order in one world (the paper's loop).
- :class:`ProcessEvaluator` evaluates them in this process and ``workers - 1`` spawned worker
  processes, each with its own :class:`~stackplan.physics.World`. Every task is queued on the
  pool; whenever this process is free it takes the last task no worker has started yet, so no
  process waits while work is left and the workers' start-up overlaps useful work.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError, StackplanError
from stackplan.paramcheck import is_integer
from stackplan.physics.world import SimParams, World

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

    from stackplan.planning.paper import PaperParams, Trial
    from stackplan.planning.stack import Level

log = logging.getLogger(__name__)

#: ``on_trial(task_index, trial)``: called in the calling thread for every evaluated candidate.
TrialCallback = Callable[[int, "Trial"], None]

#: ``evaluate(levels, obj, rotations, *, params, world, on_trial, offsets)``: one object's
#: candidates on a stack, in sample order. A module-level function, so worker processes can
#: receive it.
EvaluateObject = Callable[..., "list[Trial]"]


class WorkerError(StackplanError):
    """A worker process of a parallel evaluation died (killed, out of memory)."""


@dataclass(frozen=True)
class ObjectTask:
    """One object's candidates on one stack: everything :func:`evaluate_object` needs.

    Attributes
    ----------
    levels : tuple of Level
        The stack, bottom first, at its planned poses.
    obj : ObjectDef
        The object under test.
    rotations : tuple of scipy Rotation
        The orientations to try, in sample order (drawn by the caller).
    offsets : tuple of (x, y) or None
        Per orientation, where to drop it relative to the paper's point (the centroid of the
        stack's polygon of support), in units of the radius of the largest circle inside that
        polygon; None drops every one at the paper's point.
    """

    levels: tuple[Level, ...]
    obj: ObjectDef
    rotations: tuple[Rotation, ...]
    offsets: tuple[tuple[float, float], ...] | None = None


class ObjectEvaluator(Protocol):
    """Evaluates object tasks; results are in task order whatever the execution order."""

    params: PaperParams
    workers: int

    def evaluate(
        self, tasks: Sequence[ObjectTask], *, on_trial: TrialCallback | None = None
    ) -> list[list[Trial]]: ...

    def close(self) -> None: ...


def resolve_workers(workers: int) -> int:
    """``workers`` as a process count: 0 means one per core this process may use."""
    if not (is_integer(workers) and workers >= 0):
        raise ParameterError(f"workers must be an integer >= 0 (0: all cores), got {workers!r}")
    if workers == 0:
        if hasattr(os, "sched_getaffinity"):
            return len(os.sched_getaffinity(0))
        return os.cpu_count() or 1
    return int(workers)


def _evaluate(
    evaluate: EvaluateObject, task: ObjectTask, world: World, params: PaperParams, on_trial=None
) -> list[Trial]:
    return evaluate(
        task.levels,
        task.obj,
        task.rotations,
        params=params,
        world=world,
        on_trial=on_trial,
        offsets=task.offsets,
    )


class SerialEvaluator:
    """Evaluates tasks one after the other in one world (this process).

    Parameters
    ----------
    params : PaperParams
    evaluate : EvaluateObject
        Evaluates one task.
    simulation : SimParams, optional
    world : World, optional
        Use this world (it is emptied before every task and left open); by default the
        evaluator owns a new one, closed by :meth:`close`.
    """

    workers = 1

    def __init__(
        self,
        params: PaperParams,
        evaluate: EvaluateObject,
        *,
        simulation: SimParams | None = None,
        world: World | None = None,
    ) -> None:
        self.params, self.evaluate_object = params, evaluate
        self._own_world = world is None
        self.world = world if world is not None else World(simulation)

    def evaluate(
        self, tasks: Sequence[ObjectTask], *, on_trial: TrialCallback | None = None
    ) -> list[list[Trial]]:
        results = []
        for index, task in enumerate(tasks):
            report = None if on_trial is None else (lambda t, i=index: on_trial(i, t))
            results.append(_evaluate(self.evaluate_object, task, self.world, self.params, report))
        return results

    def close(self) -> None:
        if self._own_world:
            self.world.close()

    def __enter__(self) -> SerialEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- worker processes ----------------------------------------------------------------------
_WORKER: tuple[World, PaperParams, EvaluateObject] | None = None


def _init_worker(params: PaperParams, simulation: SimParams, evaluate: EvaluateObject) -> None:
    global _WORKER
    _WORKER = (World(simulation), params, evaluate)


def _ready() -> int:
    time.sleep(0.05)  # long enough for the pool to hand the next call to another process
    return os.getpid()


def _work(task: ObjectTask) -> list[Trial]:
    if _WORKER is None:  # pragma: no cover - the initializer always runs first
        raise WorkerError("worker process used before its world was created")
    world, params, evaluate = _WORKER
    return _evaluate(evaluate, task, world, params)


class ProcessEvaluator:
    """Evaluates tasks in this process and ``workers - 1`` spawned worker processes.

    The worker processes start once (spawned, each building its own world) and serve every
    :meth:`evaluate` call until :meth:`close`. Results are identical to
    :class:`SerialEvaluator`'s for the same tasks.

    Parameters
    ----------
    params : PaperParams
    evaluate : EvaluateObject
        Evaluates one task (module-level, so the workers can receive it).
    simulation : SimParams, optional
    workers : int
        Processes in all, this one included (>= 2; 0 means one per core).
    """

    def __init__(
        self,
        params: PaperParams,
        evaluate: EvaluateObject,
        *,
        simulation: SimParams | None = None,
        workers: int = 2,
    ) -> None:
        self.workers = resolve_workers(workers)
        if self.workers < 2:
            raise ParameterError(f"ProcessEvaluator needs workers >= 2, got {self.workers}")
        self.params, self.evaluate_object = params, evaluate
        simulation = simulation or SimParams()
        self._local = SerialEvaluator(params, evaluate, simulation=simulation)
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers - 1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(params, simulation, evaluate),
        )

    def warm_up(self) -> None:
        """Start the worker processes now and wait until they answer (each has its world).

        Otherwise they start with the first :meth:`evaluate`, which then runs its first tasks
        here while they import (about a CPU second each).
        """
        futures = [self._pool.submit(_ready) for _ in range(self.workers - 1)]
        try:
            for future in futures:
                future.result()
        except BrokenProcessPool as exc:
            raise WorkerError(f"a worker process of the evaluation died ({exc})") from None

    def evaluate(
        self, tasks: Sequence[ObjectTask], *, on_trial: TrialCallback | None = None
    ) -> list[list[Trial]]:
        results: list[list[Trial] | None] = [None] * len(tasks)
        futures: dict[Future, int] = {self._pool.submit(_work, t): i for i, t in enumerate(tasks)}
        stealable = list(futures)  # queued on the pool; this process takes them from the back

        def collect(done: Sequence[Future]) -> None:
            for future in done:
                index = futures.pop(future)
                try:
                    trials = future.result()
                except BrokenProcessPool as exc:
                    raise WorkerError(f"a worker process of the evaluation died ({exc})") from None
                results[index] = trials
                if on_trial is not None:
                    for trial in trials:
                        on_trial(index, trial)

        try:
            while stealable:
                future = stealable.pop()
                if not future.cancel():  # a worker has it already (running or next in line)
                    continue
                index = futures.pop(future)
                report = None if on_trial is None else (lambda t, i=index: on_trial(i, t))
                results[index] = _evaluate(
                    self.evaluate_object, tasks[index], self._local.world, self.params, report
                )
                collect([f for f in futures if f.done()])
            while futures:
                done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                collect(list(done))
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        missing = [i for i, r in enumerate(results) if r is None]
        if missing:  # pragma: no cover - every future was collected or evaluated here
            raise WorkerError(f"tasks {missing} of the parallel evaluation were never evaluated")
        return [r for r in results if r is not None]

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._local.close()

    def __enter__(self) -> ProcessEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_evaluator(
    params: PaperParams,
    evaluate: EvaluateObject,
    *,
    simulation: SimParams | None = None,
    world: World | None = None,
) -> SerialEvaluator | ProcessEvaluator:
    """The evaluator ``params.workers`` asks for: serial for 1, processes for more."""
    workers = resolve_workers(params.workers)
    if workers == 1:
        return SerialEvaluator(params, evaluate, simulation=simulation, world=world)
    return ProcessEvaluator(params, evaluate, simulation=simulation, workers=workers)
