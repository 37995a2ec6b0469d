"""Where runs execute: in this process, on a local process pool, or on a Ray cluster.

Every executor has one method, :meth:`map_unordered`, that runs a picklable top-level function
over tasks and yields ``(task, result)`` pairs as runs finish, keeping at most
:attr:`slots` tasks in flight (so "running" in the progress display is exact and a cluster is not
flooded). The function must not raise for a failed run; it returns the failure as data.

- :class:`SerialExecutor` runs in the calling process (debugging, profiling).
- :class:`PoolExecutor` is the default: one spawned worker process per core, each building its
  own physics worlds (pybullet clients are per process and never shared).
- :class:`RayExecutor` runs the same function as Ray tasks; ``ray`` is imported only here, on
  use. With no address it starts a local Ray instance; an already initialised Ray (for example
  one a test started) is used as it is and left running.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, TypeVar

from stackplan.errors import ParameterError, StackplanError

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")

#: ``--executor`` choices.
EXECUTORS = ("pool", "ray", "serial")


class ExecutorError(StackplanError):
    """An executor lost its workers (a worker killed, out of memory, a cluster gone)."""


class Executor(Protocol):
    """Runs ``fn`` over tasks, yielding ``(task, result)`` as each finishes."""

    name: str

    @property
    def slots(self) -> int:
        """How many tasks run at once."""
        ...

    def map_unordered(
        self,
        fn: Callable[[T], R],
        tasks: Iterable[T],
        *,
        on_submit: Callable[[T], None] | None = None,
    ) -> Iterator[tuple[T, R]]: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


def available_cores() -> int:
    """Cores this process may use (its CPU affinity where the OS tells it)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


class SerialExecutor:
    """Runs every task in the calling process, one after another."""

    name = "serial"

    @property
    def slots(self) -> int:
        return 1

    def map_unordered(self, fn, tasks, *, on_submit=None):
        for task in tasks:
            if on_submit is not None:
                on_submit(task)
            yield task, fn(task)

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def _ignore_sigint() -> None:
    # Workers leave Ctrl-C to the parent, which stops them; no tracebacks from every child.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolExecutor:
    """A local pool of spawned worker processes, one per core by default.

    Parameters
    ----------
    workers : int, optional
        Number of worker processes (default: the cores this process may use).

    Workers are started with ``spawn``, never ``fork``, so no physics client, lock or thread of
    the parent leaks into them.
    """

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise ParameterError(f"workers must be >= 1, got {workers}")
        self.workers = workers or available_cores()
        self._pool: ProcessPoolExecutor | None = None

    @property
    def slots(self) -> int:
        return self.workers

    def __enter__(self) -> PoolExecutor:
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_sigint,
        )
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is None:
            return
        if exc[0] is None:
            self._pool.shutdown(wait=True)
        else:
            self._stop()
        self._pool = None

    def _stop(self) -> None:
        """Cancel queued tasks and end running workers at once (interrupt or failure)."""
        pool = self._pool
        if pool is None:
            return
        terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
        if terminate is not None:
            terminate()
            return
        # shutdown() forgets the worker processes, so take them first; without terminating them
        # the interpreter would wait at exit for every running run to finish
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            if process.is_alive():
                process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        # join() can return the moment a dying worker closes its pipe, before it is reaped
        deadline = time.monotonic() + 5.0
        for process in processes:
            process.join(timeout=max(0.0, deadline - time.monotonic()))
            while process.exitcode is None and time.monotonic() < deadline:
                time.sleep(0.01)

    def map_unordered(self, fn, tasks, *, on_submit=None):
        if self._pool is None:
            raise RuntimeError("use PoolExecutor as a context manager")
        queue = iter(tasks)
        in_flight: dict[Future, Any] = {}

        def fill() -> None:
            while len(in_flight) < self.workers:
                task = next(queue, _DONE)
                if task is _DONE:
                    return
                in_flight[self._pool.submit(fn, task)] = task
                if on_submit is not None:
                    on_submit(task)

        try:
            fill()
            while in_flight:
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    task = in_flight.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        raise ExecutorError(
                            "a worker process died (killed, or out of memory); finished runs "
                            "are saved, run the same command again to resume"
                        ) from None
                    yield task, result
                fill()
        except BaseException:
            self._stop()
            raise


_DONE = object()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ParameterError("--executor ray needs Ray: pip install 'stackplan[ray]'") from None
    return ray


class RayExecutor:
    """Runs tasks on a Ray cluster (or a local Ray instance).

    Parameters
    ----------
    address : str, optional
        A cluster's address (``ray://host:10001``, ``host:6379`` or ``auto``); None starts a
        local instance unless Ray is already initialised or ``RAY_ADDRESS`` is set.
    slots : int, optional
        Tasks in flight (default: the cluster's CPUs).

    Every node needs stackplan installed and the objects folder at the same path.
    """

    name = "ray"

    def __init__(self, address: str | None = None, *, slots: int | None = None) -> None:
        self._ray = _import_ray()
        self.address = address
        self._slots = slots
        self._owns = False

    @property
    def slots(self) -> int:
        if self._slots is not None:
            return self._slots
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def __enter__(self) -> RayExecutor:
        ray = self._ray
        if not ray.is_initialized():
            try:
                ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = self.address or "a local instance"
                raise ExecutorError(f"cannot start Ray on {where} ({exc})") from None
            self._owns = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._owns:
            self._ray.shutdown()
            self._owns = False

    def map_unordered(self, fn, tasks, *, on_submit=None):
        ray = self._ray
        remote = ray.remote(num_cpus=1)(fn)
        queue = iter(tasks)
        in_flight: dict[Any, Any] = {}
        slots = self.slots

        def fill() -> None:
            while len(in_flight) < slots:
                task = next(queue, _DONE)
                if task is _DONE:
                    return
                in_flight[remote.remote(task)] = task
                if on_submit is not None:
                    on_submit(task)

        try:
            fill()
            while in_flight:
                done, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in done:
                    task = in_flight.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        raise ExecutorError(
                            f"a Ray task failed outside the run ({type(exc).__name__}); "
                            "finished runs are saved, run the same command again to resume"
                        ) from None
                    yield task, result
                fill()
        except BaseException:
            for ref in in_flight:
                with contextlib.suppress(Exception):  # it may have finished meanwhile
                    ray.cancel(ref, force=True)
            raise


def make_executor(name: str, *, workers: int | None = None, address: str | None = None) -> Executor:
    """The executor ``name`` (:data:`EXECUTORS`) with its options."""
    if name == "pool":
        return PoolExecutor(workers)
    if name == "ray":
        return RayExecutor(address, slots=workers)
    if name == "serial":
        return SerialExecutor()
    raise ParameterError(f"unknown executor {name!r} (known: {', '.join(EXECUTORS)})")
