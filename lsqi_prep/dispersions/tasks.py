"""The work of one dispersion, as pure functions of picklable tasks (run by any engine).

:func:`build_dispersion` builds one dispersion's table from a :class:`DispersionTask` and
returns a small :class:`DispersionResult` (no arrays), so a process pool or a Dask cluster runs
it unchanged and the coordinator never holds a model.  :func:`selection_models` reads one
dispersion's models for a joint gridpoint selection and returns only their candidate rows.

What the coordinator's environment decides travels in the task (:func:`coordinator_settings`):
the table time fixed by ``SOURCE_DATE_EPOCH`` and the BLAS thread count.  A worker applies them
to the task alone (the thread limit with threadpoolctl, the time as the table's
``created_utc``), so a worker started without them writes the same bytes.  A task runs with
the C heap keeping what it frees (:mod:`.heap`: Dask's workers are started with glibc tuned to
hand every large block back at once, which cost a task a third of its time).

The coordinator imports this module to name the task functions and make the tasks; the build's
own modules (numpy's linear algebra, h5py) are imported by the functions that run on the
workers, where :mod:`.worker` has them ready, so a coordinator with nothing to choose never
imports them and leaves both cores to the workers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import time
from pathlib import Path

from .. import __version__
from ..errors import LsqiError
from ..manifest import Manifest
from ..modeset import file_sha256
from ..reproducible import source_date_utc
from .heap import reusing_heap

#: Environment variables that set the BLAS thread count, in the order they are looked at.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@dataclasses.dataclass(frozen=True)
class Settings:
    """The coordinator's decisions that every task applies.

    Attributes
    ----------
    created_utc : str or None
        The tables' time (from ``SOURCE_DATE_EPOCH``); None: each table's build time.
    blas_threads : int
        BLAS threads per task (default 1: the workers are the parallelism).
    """

    created_utc: str | None = None
    blas_threads: int = 1


def coordinator_settings(environ=os.environ) -> Settings:
    """The :class:`Settings` this process's environment gives."""
    threads = 1
    for name in THREAD_VARIABLES:
        value = environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            threads = int(value)
            break
    return Settings(source_date_utc(environ), threads)


@dataclasses.dataclass(frozen=True)
class DispersionTask:
    """One dispersion to build.

    Attributes
    ----------
    manifest : Manifest
        The whole set's manifest (absolute paths); the task expands it for ``dispersion``.
    dispersion : int or str
    output : str
        Absolute path of the table.
    gridpoints : (list of int, dict) or None
        A joint choice ``(point_ids, notes)``; None: the manifest's own, per dispersion.
    gridpoints_sha256 : str
        Digest of that choice ("" for none), compared on resume.
    settings : Settings
    previous : dict or None
        The dispersion's entry of an earlier ``index.json`` (``--resume``): the table is kept
        when it validates, its digest is the one recorded and every input is unchanged.
    digests : dict or None
        The inputs' digests, when the coordinator had them taken already on this resume (to
        keep an earlier joint choice, :func:`input_digests`); None: the task takes them.
    """

    manifest: Manifest
    dispersion: int | str
    output: str
    gridpoints: tuple | None
    gridpoints_sha256: str
    settings: Settings
    previous: dict | None = None
    digests: dict | None = None


@dataclasses.dataclass(frozen=True)
class DispersionResult:
    """What a task reports back: small, JSON-ready.

    Attributes
    ----------
    dispersion : int or str
    status : str
        ``"ok"`` or ``"failed"``.
    skipped : bool
        Kept from an earlier build (``--resume``).
    sha256 : str or None
        Of the table file.
    inputs : dict of str to str
        Input file -> sha256.
    findings : int
        Warnings of the build.
    message : str or None
        Why it failed.
    models : int
    seconds, read_seconds : float
        Wall time of the task, and of reading and preparing its models.
    gridpoints : dict or None
        The selection's figures when each dispersion chose its own.
    """

    dispersion: int | str
    status: str
    skipped: bool = False
    sha256: str | None = None
    inputs: dict = dataclasses.field(default_factory=dict)
    findings: int = 0
    message: str | None = None
    models: int = 0
    seconds: float = 0.0
    read_seconds: float = 0.0
    gridpoints: dict | None = None


#: What tasks keep in the process that runs them from one task to the next (a check's nominal
#: models), as functions that let it go: an engine calls :func:`release` where its tasks ran
#: when it closes, so that a long-lived worker (Dask's) does not hold a set's models after it.
_KEPT: list = []


def keeps(forget) -> None:
    """Register ``forget()``, which lets go of something tasks keep in their process."""
    _KEPT.append(forget)


def release() -> None:
    """Let go of everything tasks keep in this process (see :func:`keeps`)."""
    for forget in _KEPT:
        forget()


@contextlib.contextmanager
def running(settings: Settings):
    """How every task runs: with the coordinator's BLAS thread count (threadpoolctl) and a C
    heap that keeps what it frees (:mod:`.heap`)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=settings.blas_threads, user_api="blas"), reusing_heap():
        yield


def _input_digests(man: Manifest, known: dict) -> dict:
    """Every input file's digest (``known``: digests the readers computed already)."""
    out = {}
    for spec in man.models:
        for p in spec.paths():
            key = str(p)
            if key not in out:
                out[key] = known.get(key) or file_sha256(p)
    return out


def input_digests(task: DispersionTask) -> dict | str:
    """The digests of every input file of ``task``'s dispersion (what ``index.json`` records
    as its ``inputs``), or why they cannot be taken."""
    try:
        return _input_digests(task.manifest.for_dispersion(task.dispersion), {})
    except (LsqiError, OSError) as e:
        return str(e)


def selection_digest(gridpoints: tuple | None) -> str:
    """A digest of a joint gridpoint choice (ids and notes), "" for none."""
    if gridpoints is None:
        return ""
    text = json.dumps([gridpoints[0], gridpoints[1]], sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _unchanged(task: DispersionTask, man: Manifest) -> dict | None:
    """The input digests when ``task.previous`` still describes a valid table, else None:
    the manifest, gridpoint choice, inputs and table bytes unchanged (by digest), and the
    table valid by this version's rules (validated when another version wrote it)."""
    from ..table import validate_table

    prev = task.previous
    out = Path(task.output)
    if (
        not prev
        or prev.get("status") != "ok"
        or prev.get("manifest_sha256") != man.sha256
        or prev.get("gridpoints_sha256", "") != task.gridpoints_sha256
        or not out.is_file()
    ):
        return None
    digests = task.digests if task.digests is not None else _input_digests(man, {})
    if digests != prev.get("inputs") or file_sha256(out) != prev.get("sha256"):
        return None
    # The bytes this version wrote and checked: validating them again would find the same.
    # A table of another version is validated by this one's rules.
    if prev.get("tool_version") != __version__ and any(
        f.severity == "error" for f in validate_table(out)
    ):
        return None
    return digests


def kept_result(
    d, prev: dict, inputs: dict, models: int = 0, seconds: float = 0.0
) -> DispersionResult:
    """The result of a dispersion whose earlier table is kept, from its earlier index entry
    ``prev``: ``--resume``, or an interrupted resume that did not reach it."""
    return DispersionResult(
        d,
        "ok",
        skipped=True,
        sha256=prev.get("sha256"),
        inputs=inputs,
        findings=int(prev.get("findings", 0)),
        models=models,
        seconds=seconds,
        gridpoints=prev.get("gridpoints"),
    )


def build_dispersion(task: DispersionTask) -> DispersionResult:
    """Build (or, on resume, keep) one dispersion's table.  Never raises for bad input: a
    broken model fails its dispersion only, with the message."""
    from ..build import build_table

    t0 = time.perf_counter()
    d = task.dispersion
    try:
        with running(task.settings):
            man = task.manifest.for_dispersion(d)
            kept = _unchanged(task, man)
            if kept is not None:
                return kept_result(
                    d, task.previous, kept, len(man.models), time.perf_counter() - t0
                )
            Path(task.output).parent.mkdir(parents=True, exist_ok=True)
            summary = build_table(
                man,
                task.output,
                gridpoints=task.gridpoints,
                created_utc=task.settings.created_utc,
            )
        known = {
            str(spec.source): m["source_sha256"]
            for spec, m in zip(man.models, summary.models, strict=True)
            if m["source_sha256"]
        }
        return DispersionResult(
            d,
            "ok",
            sha256=file_sha256(task.output),
            inputs=_input_digests(man, known),
            findings=len(summary.warnings),
            models=len(summary.models),
            seconds=time.perf_counter() - t0,
            read_seconds=summary.read_seconds,
            gridpoints=None if task.gridpoints is not None else _own_selection(summary),
        )
    except (LsqiError, OSError, UnicodeDecodeError) as e:
        return DispersionResult(d, "failed", message=str(e), seconds=time.perf_counter() - t0)
    except Exception as e:  # an internal error fails this dispersion, not the batch
        return DispersionResult(
            d,
            "failed",
            message=f"internal error: {type(e).__name__}: {e}",
            seconds=time.perf_counter() - t0,
        )


def _own_selection(summary) -> dict:
    return {"cond": {m["name"]: m["cond_A"] for m in summary.models}}


def selection_models(task: DispersionTask) -> tuple | str:
    """One dispersion's models as a joint gridpoint selection reads them, or the error
    message when they cannot be read.

    Returns
    -------
    models : list of PreparedModel
        In flight order, each with only the rows the selection can use
        (:func:`lsqi_prep.load.fit_rows`): a few hundred kB a model go back to the
        coordinator, not the model.
    points : list of (n,) int64
        The points of each model at the pool, all components (what the segments are planned
        from).
    """
    from ..load import fit_rows, load_models

    try:
        with running(task.settings):
            man = task.manifest.for_dispersion(task.dispersion)
            prepared = load_models(man)
            return [fit_rows(man, pm) for pm in prepared], [pm.modes.point_ids for pm in prepared]
    except (LsqiError, OSError, UnicodeDecodeError) as e:
        return str(e)
