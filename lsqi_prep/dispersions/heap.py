"""The C heap a task runs with, where the worker's environment tuned it for other work.

Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``
(``distributed.nanny.pre-spawn-environ``), so that a worker hands freed memory back to the
system at once.  Fixing that threshold also fixes glibc's mmap threshold at 128 KiB: every
array of 128 KiB or more is then mapped anew and its pages faulted in, and memory freed at the
top of the heap is returned and faulted in again by the next allocation.  The readers' block
arrays and the table image are of that size: on such a worker a dispersion's task took 1.3 to
2 times as long, some 1,700 page faults a model instead of 30.  :func:`reusing_heap` raises both
thresholds to glibc's upper default (32 MiB) while tasks run, and when the last one ends sets
back what the environment asked for and trims the heap, so the worker keeps no more memory
between tasks than it was told to.  Without such an environment, or without glibc, it does
nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator, Mapping

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: glibc's mmap threshold before it adapts (and for good once a threshold is fixed).
_MMAP_DEFAULT = 128 * 1024
#: glibc's upper bound for its adaptive mmap threshold on 64-bit systems.
_WHILE_RUNNING = 32 * 1024 * 1024
_INT_MAX = 2**31 - 1  # mallopt takes a C int

_lock = threading.Lock()
_running = 0


def _glibc():
    """The C library when it is glibc (whose ``mallopt`` these parameters are), else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        os.confstr("CS_GNU_LIBC_VERSION")
        libc = ctypes.CDLL(None)
        libc.mallopt, libc.malloc_trim  # noqa: B018 (both must exist)
    except (OSError, ValueError, AttributeError):
        return None
    return libc


def _asked(environ: Mapping[str, str]) -> tuple[int, int] | None:
    """``(trim, mmap)`` thresholds the environment fixed (None when it fixed no trim
    threshold, or gave one that is not a number)."""
    trim = environ.get("MALLOC_TRIM_THRESHOLD_", "")
    mmap = environ.get("MALLOC_MMAP_THRESHOLD_", str(_MMAP_DEFAULT))
    if not (trim.isdigit() and mmap.isdigit()):
        return None
    return min(int(trim), _INT_MAX), min(int(mmap), _INT_MAX)


@contextlib.contextmanager
def reusing_heap(environ: Mapping[str, str] = os.environ) -> Iterator[None]:
    """Run the body with freed memory kept for reuse (see the module docstring); nested and
    concurrent uses (a Dask worker with several threads) share one setting."""
    global _running
    asked = _asked(environ)
    libc = None if asked is None else _glibc()
    if libc is None:
        yield
        return
    trim, mmap = asked
    with _lock:
        if _running == 0:
            libc.mallopt(_M_MMAP_THRESHOLD, max(mmap, _WHILE_RUNNING))
            libc.mallopt(_M_TRIM_THRESHOLD, max(trim, _WHILE_RUNNING))
        _running += 1
    try:
        yield
    finally:
        with _lock:
            _running -= 1
            if _running == 0:
                libc.mallopt(_M_TRIM_THRESHOLD, trim)
                libc.mallopt(_M_MMAP_THRESHOLD, mmap)
                libc.malloc_trim(0)
