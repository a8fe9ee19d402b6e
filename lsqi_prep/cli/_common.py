"""What every ``lsqi-prep`` command shares: exit codes, the mapping of errors to them, outputs
that never overwrite inputs, JSON that is always valid, and progress on stderr.

Library errors become a one-line message on stderr, never a traceback (set
``LSQI_PREP_DEBUG=1`` to see one for an internal error).
"""

from __future__ import annotations

import functools
import os
import select
import sys
import threading
import time
import warnings
from collections.abc import Iterable
from pathlib import Path

import click
import orjson

from ..errors import LsqiError, SelectionError

#: 0 success, 1 findings (validate, check), 2 bad input or usage, 3 internal error.
EXIT_OK, EXIT_FINDINGS, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
#: A command whose reader went away (``... | head``) ends as a Unix tool killed by SIGPIPE.
EXIT_PIPE = 128 + 13


def _fail(message: str, code: int) -> None:
    click.echo(f"lsqi-prep: error: {message}", err=True)
    sys.exit(code)


def _os_message(e: OSError) -> str:
    """``path: what`` for an OSError, in words (``[Errno 28] ...`` becomes the strerror)."""
    what = (e.strerror or str(e)).lower()
    return f"{e.filename}: {what}" if e.filename else what


def guarded(fn):
    """Map library errors to exit 2 and anything unexpected to exit 3, without a traceback.

    numpy's RuntimeWarnings (overflow, invalid values in bad data) are not shown: what they
    warn of is reported as a finding or an error in words, or is harmless.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                return fn(*args, **kwargs)
        except (click.exceptions.Exit, click.ClickException, click.Abort, SystemExit):
            raise
        except BrokenPipeError as e:
            if _stdout_gone():
                _quiet_pipe()
            _internal(e)  # another pipe of the command broke (one to a worker process)
        except LsqiError as e:
            _fail(str(e), e.exit_code)
        except OSError as e:
            _fail(_os_message(e), EXIT_INPUT)
        except UnicodeDecodeError as e:
            _fail(str(e), EXIT_INPUT)
        except KeyboardInterrupt:
            _fail("interrupted", 130)
        except Exception as e:
            _internal(e)

    return wrapper


def _internal(e: Exception) -> None:
    """An internal error: say so plainly (the traceback with ``LSQI_PREP_DEBUG=1``)."""
    if os.environ.get("LSQI_PREP_DEBUG"):
        raise e
    _fail(
        f"internal error: {type(e).__name__}: {e} (rerun with LSQI_PREP_DEBUG=1 for a "
        "traceback, and please report it)",
        EXIT_INTERNAL,
    )


def _stdout_gone() -> bool:
    """Whether the reader of stdout has gone (a pipe whose other end is closed), or this
    cannot be told (stdout without a file descriptor): a broken pipe is then taken as it."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return True


def _quiet_pipe() -> None:
    """The reader of stdout is gone: leave without a message, as ``cat`` does."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    sys.exit(EXIT_PIPE)


# --------------------------------------------------------------------------- outputs
def _same_file(a: Path, b: Path) -> bool:
    try:
        sa, sb = a.stat(), b.stat()
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def refuse_overwriting_inputs(output, inputs: Iterable, option: str) -> None:
    """Refuse (exit 2) when ``output`` is one of the command's ``inputs``.

    Compared after resolving symlinks and ``..``, and by device and inode, so a hard link or
    a symlink to an input counts as the input.

    Raises
    ------
    SelectionError
        Naming the option, the output and the input it would destroy.
    """
    if output is None or str(output) == "-":
        return
    out = Path(output)
    real = Path(os.path.realpath(out))
    for p in inputs:
        p = Path(p)
        if real == Path(os.path.realpath(p)) or _same_file(out, p):
            raise SelectionError(
                f"{option} {output}: that is an input of this command ({p}); "
                "choose another output file"
            )


def refuse_stdout(output, option: str, what: str) -> None:
    """Refuse ``-`` (stdout) for a binary output."""
    if str(output) == "-":
        raise SelectionError(f"{option} -: {what} is a binary file; give a file name")


# --------------------------------------------------------------------------- JSON
def dumps(doc, *, indent: bool = False) -> str:
    """Strict JSON: unknown (non-finite) numbers as ``null``, never bare ``NaN``.

    ``indent`` gives the two-space layout for people; the default is one line (a stream's).
    Floats are written in the shortest form that reads back exactly.
    """
    option = orjson.OPT_SERIALIZE_NUMPY | (orjson.OPT_INDENT_2 if indent else 0)
    return orjson.dumps(doc, option=option).decode()


# --------------------------------------------------------------------------- progress
def progress_printer():
    """``report(i, n, what)`` printing ``[i/n] what`` on one refreshed stderr line."""

    def report(i, n, what):
        click.echo(f"\r[{i}/{n}] {what}\033[K", err=True, nl=(i == n))

    return report


#: The stages of a dispersed set's progress (:data:`lsqi_prep.dispersions.batch.Progress`):
#: how each is named on its line, and what its count says was done to a dispersion.
_STAGES = {
    "compare": ("gridpoint sample", " unchanged since the earlier build"),
    "sample": ("gridpoint sample", " read"),
    "build": ("build", ""),
    "check": ("check", " read"),
}


def set_progress(terminal: bool, every: float = 10.0, beat: bool | None = None):
    """Progress of a dispersed set on stderr, stage by stage (``report(done, total, what,
    stage)``): a bar per stage on a terminal, else a plain line every ``every`` seconds and at
    the end of each stage; the joint gridpoint choice as a line when it starts and ends.  A
    stage's rate counts from the end of what came before it, and leaves out the time of a
    choice that interrupts it.

    Off a terminal a line also comes every ``every`` seconds while nothing finishes (a thread
    beside the work, ``beat``, default on there), saying where the work stands, so that a
    long task or a stalled cluster is not silence.  Call ``report.close()`` when done.
    """
    now = time.monotonic()
    state = {"stage": None, "t0": now, "last": now, "failed": 0, "open": False, "line": None}
    mark = [now, now]  # when the last stage or choice ended; when the running choice began
    choosing = [False]
    lock = threading.Lock()

    def say(text: str, now: float) -> None:
        state["last"] = now
        click.echo(text, err=True)

    def report(i, n, what, stage="build"):
        with lock:
            _report(i, n, what, stage)

    def _report(i, n, what, stage):
        now = time.monotonic()
        if stage in ("choose", "note"):
            if state["open"]:  # a bar in the middle of its line
                click.echo("", err=True)
                state["open"] = False
            say(what, now)
            if stage == "note":
                return
            if i == 0:
                mark[1] = now
                choosing[0] = True
            else:
                state["t0"] += now - mark[1]
                mark[0] = now
                choosing[0] = False
            return
        if stage != state["stage"]:
            state.update(stage=stage, t0=mark[0], last=mark[0], failed=0)
        state["failed"] += what.endswith(": failed")
        elapsed = now - state["t0"]
        rate = i / max(elapsed, 1e-9)
        eta = (n - i) / rate if rate > 0 else 0.0
        label, done = _STAGES.get(stage, (stage, ""))
        state["line"] = (label, f"{i}/{n} dispersions{done}, {state['failed']} failed", i == n)
        tail = (
            f"{i}/{n} dispersions{done}, {state['failed']} failed, {rate:.2f}/s, {eta:.0f} s left"
        )
        if terminal:
            width = 30
            bar = "#" * round(width * i / n) + "-" * (width - round(width * i / n))
            click.echo(f"\r{label}: [{bar}] {tail}\033[K", err=True, nl=(i == n))
            state["open"] = i != n
        elif now - state["last"] >= every or i == n:
            say(f"{label}: {tail} ({elapsed:.1f} s)", now)
        if i == n:
            mark[0] = now

    def beating(stop: threading.Event) -> None:
        while not stop.wait(min(1.0, every)):
            with lock:
                now = time.monotonic()
                if now - state["last"] < every:
                    continue
                line = state["line"]
                if choosing[0]:
                    text = f"gridpoints: still choosing ({now - mark[1]:.0f} s)"
                elif line is None or line[2]:
                    what = "first results" if line is None else "next stage's first results"
                    text = f"working: waiting for the {what} ({now - mark[0]:.0f} s)"
                else:
                    label, where, _ = line
                    text = f"{label}: {where}, still working ({now - state['t0']:.1f} s)"
                say(text, now)

    stop = threading.Event()
    thread = None
    if beat if beat is not None else not terminal:
        thread = threading.Thread(target=beating, args=(stop,), daemon=True, name="progress")
        thread.start()

    def close() -> None:
        stop.set()
        if thread is not None:
            thread.join()

    report.close = close
    return report
