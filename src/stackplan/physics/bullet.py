"""pybullet, imported once without its banner: the one module that imports it.

pybullet's C extension prints ``pybullet build time: ...`` on the process's standard streams
when it is first imported, and some of its C code prints when a client connects. Those lines
would land in every command's output (a ``--json`` report included) and in every worker
process's. Here the import runs with file descriptors 1 and 2 pointed at a temporary file; what
pybullet printed is logged at debug level instead (``stackplan -vv`` shows it). Worker
processes import pybullet through this module too, so they are quiet as well.

Everything else imports ``pybullet`` and ``BulletClient`` from here.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import IO

log = logging.getLogger(__name__)


@functools.cache
def _c_library() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(None)
    except (OSError, TypeError):  # pragma: no cover - no C library of the process to load
        return None


def _flush_c_stdio() -> None:
    """Flush the C library's ``stdout`` buffer (``printf`` output of extension modules), so
    what was printed while a stream was redirected goes where it was redirected to."""
    library = _c_library()
    if library is not None:
        with contextlib.suppress(AttributeError):
            library.fflush(None)


@contextlib.contextmanager
def redirected_fds(sink: IO[bytes], fds: tuple[int, ...] = (1, 2)) -> Iterator[None]:
    """Point the file descriptors ``fds`` at ``sink`` (a binary file) while the block runs.

    C code writes to file descriptors, not to :data:`sys.stdout`, so only this silences it.
    Python's own buffered output is flushed first, so nothing of it is lost; a descriptor that
    is not open is left alone.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()
    saved: list[tuple[int, int]] = []
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # not open (a daemon without streams): nothing to silence
                continue
            os.dup2(sink.fileno(), fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


@contextlib.contextmanager
def quiet(fds: tuple[int, ...] = (1, 2)) -> Iterator[None]:
    """Run the block with what C code prints on ``fds`` (default: stdout and stderr) logged
    at debug level instead."""
    with tempfile.TemporaryFile() as sink:
        with redirected_fds(sink, fds):
            yield
        sink.seek(0)
        printed = sink.read().decode(errors="replace").strip()
    for line in printed.splitlines():
        log.debug("%s", line)


with quiet():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet", "quiet", "redirected_fds"]
