"""Engines that run tasks: in this process, on a local process pool, on a Dask cluster.

An engine maps a pure function over tasks and yields ``(task, result)`` as results come in
(any order); after an interrupt its ``drain()`` yields the results of the tasks still running
and starts no more; its ``notes()`` say what it noticed that a user may want to change (Dask
workers that run the statistical profiler).  At most ``window`` tasks are out at once, so the
coordinator holds a bounded number of tasks and results whatever the number of dispersions.
The functions are the ones of :mod:`.tasks`: picklable in and out.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import importlib
import itertools
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import socket
from collections.abc import Callable, Iterable, Iterator

from ..errors import LsqiError

#: Imported by every worker before its first task (:mod:`.worker`).
WORKER = "lsqi_prep.dispersions.worker"

#: ``lost(task, message) -> result``: what an engine yields for a task whose worker process died
#: under it (killed by the system for memory, or a crash in a native library): the task fails,
#: the others go on.  Without it, the engine raises.
Lost = Callable[[object, str], object]

#: The message a lost task gets.
WORKER_DIED = (
    "its worker process died while running it (killed, for example by the system when out of "
    "memory, or by a crash in a native library)"
)


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class SerialEngine:
    """Every task in this process, one after the other (``--jobs 1``)."""

    workers = 1
    name = "serial"

    def map(self, fn: Callable, tasks: Iterable, lost: Lost | None = None) -> Iterator[tuple]:
        """``(task, fn(task))`` in order (a task that kills this process kills the build)."""
        for task in tasks:
            yield task, fn(task)

    def drain(self) -> Iterator[tuple]:
        """After an interrupt: nothing runs beside the caller here."""
        return iter(())

    def notes(self) -> list[str]:
        """What the engine noticed that a user may want to change (none here)."""
        return []

    def close(self) -> None:
        """Let go of what the tasks kept in this process (:func:`.tasks.release`)."""
        from .tasks import release

        release()


class ProcessEngine:
    """A local pool of ``jobs`` worker processes (the default engine).

    Workers are forked from a small server process (``forkserver``) that has made ready what a
    worker needs (:mod:`.worker`) once, so a worker starts in milliseconds and holds no state
    of the coordinator.  The server starts here and imports while the coordinator goes on
    (create the engine before importing the build's modules, and the two imports run side by
    side).
    """

    name = "process pool"

    def __init__(self, jobs: int):
        if jobs < 1:
            raise LsqiError(f"--jobs: expected a number of workers >= 1, found {jobs}")
        self.workers = jobs
        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else None
        ctx = multiprocessing.get_context(method)
        if method == "forkserver":
            ctx.set_forkserver_preload([WORKER])
            multiprocessing.forkserver.ensure_running()
        self._ctx = ctx
        self._pool = self._new_pool()
        self._restarts = 0
        self._out: dict = {}  # the futures of the running map, by task

    def map(self, fn: Callable, tasks: Iterable, lost: Lost | None = None) -> Iterator[tuple]:
        """``(task, fn(task))`` as results come in; see :data:`Lost` for a worker that dies."""
        pending: dict = {}
        self._out = pending  # for drain()
        suspects: list = []  # in flight when a worker died: each is run again alone
        todo = iter(tasks)
        window = 2 * self.workers
        while True:
            if suspects:
                task = suspects.pop(0)
                try:
                    result = self._pool.submit(fn, task).result()
                except concurrent.futures.process.BrokenProcessPool:
                    self._restart()
                    if lost is None:
                        raise
                    result = lost(task, WORKER_DIED)
                yield task, result
                continue
            broken = False
            for task in itertools.islice(todo, window - len(pending)):
                try:
                    pending[self._pool.submit(fn, task)] = task
                except concurrent.futures.process.BrokenProcessPool:
                    # A worker died while the last results were taken: this one never ran.
                    suspects.append(task)
                    broken = True
                    break
            if not pending and not broken:
                return
            if not broken:
                done, _ = concurrent.futures.wait(
                    pending, return_when=concurrent.futures.FIRST_COMPLETED
                )
                for fut in done:
                    task = pending.pop(fut)
                    if isinstance(fut.exception(), concurrent.futures.process.BrokenProcessPool):
                        suspects.append(task)
                        broken = True
                    else:
                        yield task, fut.result()
            if broken:
                # Every task still out went down with the pool, whichever one killed it.
                for fut, task in pending.items():
                    if fut.done() and fut.exception() is None:
                        yield task, fut.result()
                    else:
                        suspects.append(task)
                pending.clear()
                self._restart()

    def _new_pool(self) -> concurrent.futures.ProcessPoolExecutor:
        # The workers leave Ctrl-C to the coordinator (a terminal sends it to the whole
        # process group): it lets the running tasks finish (drain) or stops the workers.
        return concurrent.futures.ProcessPoolExecutor(
            self.workers, mp_context=self._ctx, initializer=_ignore_interrupts
        )

    def drain(self) -> Iterator[tuple]:
        """After an interrupt: start no more tasks, and ``(task, result)`` of those already
        running as each finishes (a task whose worker died is left out).  A second interrupt
        stops the workers at once."""
        out, self._out = self._out, {}
        running = {fut: task for fut, task in out.items() if not fut.cancel()}
        try:
            for fut in concurrent.futures.as_completed(running):
                if fut.exception() is None:
                    yield running[fut], fut.result()
        except KeyboardInterrupt:
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.terminate()  # a table being written is removed by its writer
            raise

    def _restart(self) -> None:
        """A new pool in place of one a dead worker broke."""
        self._restarts += 1
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def notes(self) -> list[str]:
        """A note when worker processes died: the pool was started again that many times."""
        if not self._restarts:
            return []
        return [
            f"a worker process died {self._restarts} time(s) (killed, for example by the "
            "system when out of memory, or by a crash in a native library); the tasks it had "
            "out were run again one at a time, and any that killed its worker again failed"
        ]

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """A Dask distributed cluster at ``address`` (``dask scheduler`` and ``dask worker``
    processes started by the user).  Workers must see the files at the same paths.

    Raises
    ------
    LsqiError
        Dask is not installed (``pip install 'lsqi-prep[dask]'``), or the scheduler cannot be
        reached within ``timeout`` seconds.
    """

    name = "dask"

    def __init__(self, address: str, timeout: float = 30.0):
        try:
            import distributed
        except ImportError:
            raise LsqiError(
                "--scheduler needs Dask: pip install 'lsqi-prep[dask]' (or distributed)"
            ) from None
        self._distributed = distributed
        _refused_at_once(address)
        try:
            self._client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as e:
            raise LsqiError(
                f"--scheduler: cannot reach a Dask scheduler at {address!r}: {e}"
            ) from None
        try:
            threads = self._client.nthreads()
        except (OSError, TimeoutError) as e:
            self._client.close()
            raise LsqiError(f"--scheduler: the Dask scheduler at {address!r}: {e}") from None
        if not threads:  # workers may still be starting: wait for one, then say so
            try:
                self._client.wait_for_workers(1, timeout=timeout)
            except (TimeoutError, OSError):
                self._client.close()
                raise LsqiError(
                    f"--scheduler: the Dask cluster at {address!r} has no workers (waited "
                    f"{timeout:g} s); start them with `dask worker {address}`"
                ) from None
            threads = self._client.nthreads()
        self._started_with = set(threads)
        self.workers = max(1, sum(threads.values()))
        self._killed = 0  # tasks Dask gave up on because their workers died
        self._out: dict = {}  # the futures of the running map, by key
        self.address = address
        # Each worker gets ready now, while the coordinator imports the build's modules too (a
        # worker that is ready already returns at once).
        self._warm = [
            self._client.submit(_prepare_worker, workers=[w], pure=False) for w in threads
        ]

    def map(self, fn: Callable, tasks: Iterable, lost: Lost | None = None) -> Iterator[tuple]:
        """``(task, fn(task))`` as results come in; a task whose workers died (Dask tries it
        on others first, up to its ``allowed-failures``) is run again alone, and is
        :data:`Lost` when it kills its workers again: Dask also fails a task that only shared
        a dying worker with the one that killed it."""
        pending: dict = {}  # key -> (task, future)
        self._out = pending  # for drain()
        suspects: list = []
        todo = iter(tasks)

        def submit(task):
            fut = self._client.submit(fn, task, pure=False)
            pending[fut.key] = (task, fut)
            return fut

        first = [submit(t) for t in itertools.islice(todo, 2 * self.workers)]
        if not first:
            return
        done = self._distributed.as_completed(first, loop=self._client.loop)
        for fut in done:
            task, _ = pending.pop(fut.key)
            nxt = next(todo, None)
            try:
                result = fut.result()
            except self._distributed.KilledWorker:
                if lost is None:
                    raise
                self._killed += 1
                suspects.append(task)
                continue
            finally:
                fut.release()
                if nxt is not None:
                    done.add(submit(nxt))
            yield task, result
        for task in suspects:
            fut = self._client.submit(fn, task, pure=False)
            try:
                result = fut.result()
            except self._distributed.KilledWorker:
                result = lost(task, WORKER_DIED)
            finally:
                fut.release()
            yield task, result

    def drain(self) -> Iterator[tuple]:
        """After an interrupt: start no more tasks, and ``(task, result)`` of those sent to
        the cluster as each finishes (a task Dask has started cannot be stopped: left, it
        would write its table after the index; one that failed is left out)."""
        out, self._out = self._out, {}
        futures = {fut: task for task, fut in out.values()}
        for fut in self._distributed.as_completed(list(futures), loop=self._client.loop):
            try:
                result = fut.result()
            except Exception:
                continue
            finally:
                fut.release()
            yield futures[fut], result

    def notes(self) -> list[str]:
        """A note when tasks lost their workers, and when Dask's statistical profiler runs in
        the workers: it samples the stack of every running task every few milliseconds, CPU
        time the process pool does not spend (``make bench`` measures the workers' CPU time a
        build with it and without)."""
        said = []
        gone = set()
        if self._client.status == "running":  # else the scheduler is gone: nothing to ask
            try:
                gone = self._started_with - set(self._client.nthreads())
            except Exception:  # it went while we asked
                pass
        if gone:
            said.append(
                f"{len(gone)} of the {len(self._started_with)} Dask workers the build started "
                "with left the cluster during it (died, or were stopped); Dask ran their "
                "tasks again elsewhere"
            )
        if self._killed:
            said.append(
                f"{self._killed} task(s) lost their Dask workers (KilledWorker: a worker died "
                "under them on every try Dask allows); each was run again alone, and any that "
                "killed its worker again failed"
            )
        intervals = [
            fut.result() for fut in self._warm if fut.status == "finished" and fut.result()
        ]
        if not intervals:
            return said
        return [
            *said,
            f"Dask's statistical profiler runs in {len(intervals)} of the {len(self._warm)} "
            f"workers (a sample of each running task's stack every {intervals[0]}), which "
            "costs them CPU time on every task (make bench prints how much on its dispersed "
            "build); start the workers with "
            "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False (distributed.worker.profile."
            "enabled: false in their Dask configuration) for faster builds",
        ]

    def close(self) -> None:
        """Have every worker let go of what the tasks kept there (:func:`.tasks.release`:
        the workers outlive the command), then disconnect."""
        for fut in self._warm:
            fut.release()
        try:
            self._client.run(_release_worker)
        except Exception:  # a worker gone or unreachable keeps nothing of ours
            pass
        self._client.close()


def _ignore_interrupts() -> None:
    """A pool worker's start: SIGINT is the coordinator's to act on."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _refused_at_once(address: str) -> None:
    """Raise at once when a TCP address (``tcp://host:port``, or ``host:port``, which Dask
    reads as TCP) is malformed or nothing listens there: Dask's client would raise an
    internal ``ValueError`` for the first, and retry until its timeout, half a minute, for a
    mistyped port.

    Raises
    ------
    LsqiError
        Not ``HOST:PORT``, the connection is refused, or the host name does not resolve.
    """
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        return  # other transports: Dask's own connect decides
    host, sep, port = rest.rstrip("/").rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise LsqiError(
            f"--scheduler: expected a Dask scheduler's address, tcp://HOST:PORT (as `dask "
            f"scheduler` prints it), found {address!r}"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5.0).close()
    except (ConnectionRefusedError, socket.gaierror) as e:
        raise LsqiError(
            f"--scheduler: cannot reach a Dask scheduler at {address!r}: {e.strerror or e}"
        ) from None
    except OSError:
        return  # a timeout or an unreachable route: Dask's connect retries and reports


def _prepare_worker() -> str | None:
    """Import what a task needs; the profiler's sampling interval when this Dask worker's
    statistical profiler runs, else None."""
    importlib.import_module(WORKER)
    import dask
    from distributed import get_worker

    try:
        on = "profile" in get_worker().periodic_callbacks
    except ValueError:  # not in a worker
        return None
    return str(dask.config.get("distributed.worker.profile.interval")) if on else None


def _release_worker() -> None:
    from .tasks import release

    release()


def make_engine(jobs: int | None = None, scheduler: str | None = None):
    """The engine for ``--jobs`` / ``--scheduler``: Dask with a scheduler, else a process
    pool of ``jobs`` workers (default: the cores available), serial for one."""
    if scheduler is not None:
        if jobs is not None:
            raise LsqiError("give --jobs or --scheduler, not both (the cluster sets the workers)")
        return DaskEngine(scheduler)
    jobs = available_cores() if jobs is None else jobs
    if jobs == 1:
        return SerialEngine()
    return ProcessEngine(jobs)
