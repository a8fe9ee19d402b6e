"""Atomic file output: write to a temporary file in the target folder, then rename.

What a caller may rely on, as with git's lock files and SQLite's journal:

- A failed or interrupted write never leaves a partial file at the target path; an existing
  file there is replaced only once the new one is complete and flushed to disk (``fsync`` of
  the file, then of the folder after the rename).
- The temporary file (``.<name>.<random><suffix>`` next to the target) is removed on any
  exception, on SIGINT, and on SIGTERM and SIGHUP (which then still end the process, as they
  would have).  Only SIGKILL or a power loss can leave one behind, and the next write to the
  same target removes it.
- One writer per target: :func:`output_lock` holds an exclusive lock (``fcntl.flock`` on
  ``.<name>.lock`` next to the target, removed when released) and a second process asking for
  it is refused at once, with the first one's process id.  :func:`atomic_path` takes it for
  the write; a command holds it for its whole run by entering :func:`output_lock` first (the
  lock is re-entrant within a process).
- A full disk, a missing permission or any other failure to write is an
  :class:`~lsqi_prep.errors.OutputError` naming the requested path ("no space left on device
  writing T.h5"), never the temporary file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import signal
import tempfile
import threading
from pathlib import Path

from .errors import OutputError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None

__all__ = ["atomic_path", "atomic_text", "output_lock"]

#: Signals after which the temporary file is removed before the process ends.
CLEANUP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)
#: Targets this process holds the lock of: resolved path -> [lock fd, depth].
_held: dict[Path, list] = {}
_held_guard = threading.Lock()


class _Terminated(BaseException):
    """Raised by the signal handler so that cleanup runs before the signal ends the process."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _describe(exc: OSError, target: Path) -> str:
    if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)):
        return f"no space left on device writing {target}"
    reason = (exc.strerror or str(exc)).rstrip(".")
    return f"cannot write {target}: {reason[:1].lower()}{reason[1:]}"


@contextlib.contextmanager
def _cleanup_on_signals():
    """Turn SIGTERM and SIGHUP into an exception inside the block, then end the process.

    Only where the signal still has its default action (so the program has not claimed it)
    and only in the main thread (the only one that may set handlers).
    """
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in CLEANUP_SIGNALS:
            if signal.getsignal(sig) == signal.SIG_DFL:
                previous[sig] = signal.signal(sig, _on_signal)
    if not previous:  # nested, claimed by the program, or not the main thread
        yield
        return
    try:
        yield
    except _Terminated as exc:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        os.kill(os.getpid(), exc.signum)  # the default action: end the process now
        raise SystemExit(128 + exc.signum) from None  # should the signal be blocked
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _on_signal(signum, frame):
    for sig in CLEANUP_SIGNALS:  # one cleanup, even if more signals follow
        signal.signal(sig, signal.SIG_IGN)
    raise _Terminated(signum)


@contextlib.contextmanager
def output_lock(target: str | os.PathLike):
    """Hold the exclusive right to write ``target`` (re-entrant within a process).

    Raises
    ------
    OutputError
        Another process holds it (the message gives its process id), or the lock file cannot
        be created next to ``target``.
    """
    key = Path(os.path.abspath(target))
    with _held_guard:
        entry = _held.get(key)
        if entry is not None:
            entry[1] += 1
    if entry is not None:
        try:
            yield
        finally:
            with _held_guard:
                entry[1] -= 1
        return
    with _cleanup_on_signals():
        lock = key.parent / f".{key.name}.lock"
        fd = _acquire(lock, key)
        with _held_guard:
            _held[key] = [fd, 1]
        try:
            yield
        finally:
            with _held_guard:
                del _held[key]
            _release(lock, fd)


def _acquire(lock: Path, target: Path) -> int | None:
    if fcntl is None:  # pragma: no cover
        return None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(_describe(exc, target)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise OutputError(
                f"{target} is being written by another process (pid {holder}, lock "
                f"{lock.name}); wait until it has finished, or write elsewhere"
            ) from None
        # A holder unlinks the lock file before it lets go: make sure the file locked is still
        # the one at that path, else take the lock again on the new file.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
            return fd
        os.close(fd)


def _release(lock: Path, fd: int | None) -> None:
    if fd is None:  # pragma: no cover
        return
    with contextlib.suppress(FileNotFoundError):
        os.unlink(lock)
    os.close(fd)


def _remove_stale(folder: Path, name: str, suffix: str) -> None:
    """Remove temporary files a killed writer of ``name`` left (we hold its lock)."""
    pattern = re.compile(rf"\.{re.escape(name)}\.[a-z0-9_]{{8}}{re.escape(suffix)}\Z")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if pattern.match(entry.name) and entry.is_file(follow_symlinks=False):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str = ".tmp"):
    """Yield a temporary path next to ``target``; rename it onto ``target`` on success.

    The block should only write to the temporary path: an ``OSError`` raised in it (a full
    disk, say) becomes an :class:`~lsqi_prep.errors.OutputError` naming ``target``.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    with output_lock(target):
        _remove_stale(folder, target.name, suffix)
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
            os.close(fd)
            # mkstemp creates 0600; give the file the permissions an ordinary open() would.
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            yield Path(tmp)
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, target)
            tmp = None
            _sync_folder(folder)
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise OutputError(_describe(exc, target)) from None
        finally:
            if tmp is not None:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


@contextlib.contextmanager
def atomic_text(target: str | os.PathLike, encoding: str = "utf-8"):
    """Yield a text file handle whose content appears at ``target`` only when complete."""
    with atomic_path(target) as tmp, open(tmp, "w", encoding=encoding, newline="") as f:
        yield f


def _sync_folder(folder: Path) -> None:
    """Make the rename durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
