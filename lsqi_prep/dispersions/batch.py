"""A dispersed set: one manifest, one table per dispersion, on any engine.

:func:`build_set` plans one :class:`~.tasks.DispersionTask` per dispersion, chooses the
gridpoints jointly first when the manifest asks for it (the default with ``method: auto``:
every Monte Carlo run of a simulator then uses the same points), runs the tasks on an engine
(:mod:`.engines`), and writes ``index.json`` (:mod:`.index`).  A broken model fails its
dispersion only; the rest are built.  The coordinator keeps one small result per dispersion,
never a model: a joint selection holds, while it chooses, the candidate rows of its sample's
models (their shapes at the pool's points in the fit components) and one copy of each deck.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..atomic import output_lock
from ..errors import LsqiError, ManifestError, OutputError, SelectionError, listed
from ..manifest import Manifest
from ..modeset import file_sha256
from . import index
from .tasks import (
    DispersionResult,
    DispersionTask,
    Settings,
    build_dispersion,
    coordinator_settings,
    input_digests,
    kept_result,
    selection_digest,
    selection_models,
)

#: ``progress(done, total, what, stage)``, called by stage of a set's work: ``"compare"`` after
#: each dispersion of the sample whose inputs ``--resume`` found unchanged (to keep an earlier
#: joint choice), ``"sample"`` after each dispersion of a joint gridpoint selection's sample is
#: read, ``"choose"`` before (``done`` 0) and after (``done`` 1) the joint choice, with
#: ``what`` saying what it does, ``"build"`` after each dispersion is built or kept, and
#: ``"note"`` with a line to show as it is (an interrupted build waiting for its workers).
#: ``what`` ends in ``": failed"`` for a dispersion that failed.
Progress = Callable[[int, int, str, str], None]


@dataclasses.dataclass(frozen=True)
class SetSummary:
    """What :func:`build_set` did.

    Attributes
    ----------
    index : Path
        The ``index.json`` written.
    results : list of DispersionResult
        In the manifest's order.
    seconds : float
    engine : str
    workers : int
    gridpoints : dict
        How the gridpoints were chosen (as in ``index.json``).
    notes : tuple of str
        What the engine noticed that a user may want to change (the engine's ``notes()``).
    gridpoints_kept : bool
        ``--resume`` kept the earlier build's joint choice (:func:`earlier_choice`).
    """

    index: Path
    results: list
    seconds: float
    engine: str
    workers: int
    gridpoints: dict
    notes: tuple = ()
    gridpoints_kept: bool = False

    @property
    def failed(self) -> list:
        return [r for r in self.results if r.status != "ok"]

    @property
    def skipped(self) -> int:
        return sum(r.skipped for r in self.results)


def _earlier(folder: Path) -> dict | None:
    """The index an earlier build left in ``folder``, or None (none, or it cannot be read:
    that resumes nothing)."""
    if not (folder / index.NAME).is_file():
        return None
    try:
        return index.read_index(folder)
    except LsqiError:
        return None


def _entries(doc: dict | None) -> dict:
    """The entries of an index by id, each with the index's manifest digest and version."""
    if doc is None:
        return {}
    sha, version = doc.get("manifest_sha256"), doc.get("tool_version")
    return {
        e["id"]: {**e, "manifest_sha256": sha, "tool_version": version} for e in doc["dispersions"]
    }


def _earlier_tables(folder: Path, man: Manifest, earlier: dict | None) -> list[str]:
    """Notes on the tables an earlier index of ``folder`` listed that this set does not have
    (fewer ids, another table name): each is removed when that index was written from this
    manifest file and the table is as it recorded (by digest), else left and named."""
    if earlier is None:
        return []
    spec = man.dispersions
    now = {spec.table_name(d) for d in spec.ids}
    ours = earlier.get("manifest") == str(man.path.absolute())
    removed, left = [], []
    for e in earlier["dispersions"]:
        name = e.get("table")
        if not isinstance(name, str) or name in now:
            continue
        p = _table_file(folder, name)
        if p is None:
            continue
        if ours and e.get("sha256") and file_sha256(p) == e["sha256"] and _remove_table(p):
            removed.append(name)
        else:
            left.append(name)
    notes = []
    if removed:
        notes.append(
            f"removed {len(removed)} table(s) of the earlier build that this set no longer "
            f"has: {listed(removed, 5)}"
        )
    if left:
        why = "were changed since" if ours else "are of another manifest's build"
        notes.append(
            f"{folder} still holds {len(left)} table(s) of the earlier index that are not in "
            f"this set's index and {why}: {listed(left, 5)}"
        )
    return notes


def _table_file(folder: Path, name: str) -> Path | None:
    """``folder/name`` when it is a table file of the folder's own (a regular file inside
    it, not a link), else None: only such a file is ever removed."""
    p = folder / name
    if p.is_symlink() or not p.is_file() or not p.resolve().is_relative_to(folder.resolve()):
        return None
    return p


def _remove_table(path: Path) -> bool:
    """Remove a table the index does not list (an earlier build's), under its writers' lock;
    False when another process is writing it (it is left)."""
    try:
        with output_lock(path):
            path.unlink(missing_ok=True)
    except OutputError:
        return False
    return True


def _drop_stale(folder: Path, name: str) -> None:
    """A dispersion failed: the table an earlier build left under its name is not this
    build's (the index says failed), and goes."""
    p = _table_file(folder, name)
    if p is not None:
        _remove_table(p)


def earlier_choice(
    man: Manifest,
    earlier: dict | None,
    entries: dict,
    engine,
    settings: Settings,
    progress: Progress | None = None,
):
    """``(chosen, figures, digests)`` of an earlier build's joint gridpoint choice that
    ``--resume`` can keep, or None when it must be made again.

    The choice is kept when the earlier index was written by this version of the tool from
    this manifest (by digest), records the choice itself, was made over the sample the
    manifest names now, and every input file of every dispersion of that sample is unchanged
    (by digest, taken on the engine: the files are hashed, not read).  ``digests`` maps each
    id of the sample to its inputs' digests, for the build's tasks to compare without hashing
    the files again.
    """
    if earlier is None or not man.chooses_jointly():
        return None
    g = earlier.get("gridpoints")
    if (
        earlier.get("manifest_sha256") != man.sha256
        or earlier.get("tool_version") != __version__
        or not isinstance(g, dict)
        or g.get("selection") != "joint"
        or not isinstance(g.get("chosen"), dict)
    ):
        return None
    chosen = (g["chosen"].get("points"), g["chosen"].get("notes"))
    sample = man.dispersions.selection_sample()
    if g.get("over") != list(sample) or selection_digest(chosen) != g.get("sha256"):
        return None
    digests: dict = {}
    tasks = [DispersionTask(man, d, "", None, "", settings) for d in sample]
    for task, res in engine.map(input_digests, tasks, lost=_lost_message):
        d = task.dispersion
        if not isinstance(res, dict) or not res or res != entries.get(d, {}).get("inputs"):
            return None  # the tasks still out finish on their own; their digests go unused
        digests[d] = res
        if progress is not None:
            progress(len(digests), len(sample), f"dispersion {d}: unchanged", "compare")
    figures = {k: v for k, v in g.items() if k != "sha256"}
    return chosen, figures, digests


def joint_gridpoints(man: Manifest, engine, settings: Settings, progress: Progress | None = None):
    """``((points, notes), figures, failures)`` of a joint selection over the sample, or
    ``(None, figures, {})`` when each dispersion keeps the manifest's own rule (explicit lists,
    or ``gridpoints: each``).

    The selection is joint per group of models sharing a list (a segment, by default;
    :func:`lsqi_prep.gridpoints.plan.gridpoint_groups` of the first dispersion read): one list
    for the group's models of every dispersion of the sample.  ``points`` and ``notes`` map the
    model names of the automatic groups to their list and notes (the explicit ones are the
    manifest's in every dispersion); ``failures`` the ids of the sample that could not be read
    to the message.
    """
    spec = man.dispersions
    if not man.chooses_jointly():
        auto = any(g.method == "auto" for g in man.gridpoint_specs())
        how = "each" if auto else "explicit"
        return None, {"selection": how, "method": man.gridpoints.method}, {}

    # Only a joint selection needs this (and scipy with it): a set with the manifest's points
    # has the coordinator import none of the build.
    from ..gridpoints.plan import choose_jointly

    sample = spec.selection_sample()
    tasks = [DispersionTask(man, d, "", None, "", settings) for d in sample]
    read, failures = {}, {}
    decks: dict = {}
    for task, res in engine.map(selection_models, tasks, lost=_lost_message):
        d = task.dispersion
        if isinstance(res, str):
            failures[d] = f"cannot be read for the gridpoint selection: {res}"
        else:
            read[d] = ([_shared_deck(pm, decks) for pm in res[0]], res[1])
        if progress is not None:
            what = "failed" if d in failures else "read"
            progress(len(read) + len(failures), len(sample), f"dispersion {d}: {what}", "sample")
    if not read:
        raise SelectionError(
            "gridpoints: no dispersion of the selection sample could be read: "
            + "; ".join(f"{d}: {m}" for d, m in failures.items())
        )
    if progress is not None:
        models = sum(len(fit) for fit, _ in read.values())
        what = f"choosing jointly over {models} models of {len(read)} dispersions"
        progress(0, 1, f"gridpoints: {what}", "choose")
    t0 = time.perf_counter()
    chosen, figures = choose_jointly(man, {d: read[d] for d in sample if d in read})
    if progress is not None:
        progress(1, 1, f"gridpoints: chosen in {time.perf_counter() - t0:.1f} s", "choose")
    return chosen, figures, failures


def _shared_deck(pm, decks: dict):
    """``pm`` with the one copy of its geometry that the coordinator keeps: the dispersions
    of a set mostly share their decks, and each result brings its own copy of them."""
    g = pm.geometry
    if g is None or not g.sha256:
        return pm
    return dataclasses.replace(pm, geometry=decks.setdefault((g.files, g.sha256), g))


def build_set(
    man: Manifest,
    folder,
    engine,
    *,
    resume: bool = False,
    progress: Progress | None = None,
    settings: Settings | None = None,
) -> SetSummary:
    """Build every dispersion of ``man`` into ``folder`` and write ``folder/index.json``.

    Parameters
    ----------
    man : Manifest
        With ``dispersions`` (see :mod:`lsqi_prep.manifest`).
    folder : path
        Created if missing; the tables go where ``dispersions.table`` names them.
    engine
        From :func:`lsqi_prep.dispersions.engines.make_engine`.
    resume : bool
        Keep the tables of an earlier build that validate and whose inputs, manifest and
        gridpoints are unchanged (by digest).
    progress : callable, optional
        See :data:`Progress`.
    settings : Settings, optional
        Default: this process's environment (:func:`~.tasks.coordinator_settings`).

    Returns
    -------
    SetSummary

    Raises
    ------
    ManifestError
        A manifest without ``dispersions``.
    SelectionError
        No dispersion of a joint selection's sample can be read.
    """
    if man.dispersions is None:
        raise ManifestError("has no 'dispersions'; build it with -o TABLE.h5", path=str(man.path))
    folder = Path(folder).absolute()
    folder.mkdir(parents=True, exist_ok=True)
    if (folder / index.NAME).is_dir():
        raise OutputError(
            f"{folder / index.NAME}: expected the index file (or none), found a folder"
        )
    # One build of a folder at a time; the lock file also proves the folder writable before
    # any work is done.
    with output_lock(folder / index.NAME):
        return _build_set(man, folder, engine, resume, progress, settings)


def _build_set(man, folder, engine, resume, progress, settings) -> SetSummary:
    t0 = time.perf_counter()
    settings = coordinator_settings() if settings is None else settings
    earlier = _earlier(folder)
    previous = _entries(earlier) if resume else {}
    spec = man.dispersions
    said = []
    if resume and earlier is None and (folder / index.NAME).is_file():
        said.append(f"--resume: {folder / index.NAME} cannot be read: nothing was kept")
    kept = earlier_choice(man, earlier if resume else None, previous, engine, settings, progress)
    if kept is not None:
        chosen, figures, digests = kept
        results = {}
    else:
        chosen, figures, results = joint_gridpoints(man, engine, settings, progress)
        if chosen is not None:
            figures["chosen"] = {"points": chosen[0], "notes": chosen[1]}
        digests = {}
    results = {d: DispersionResult(d, "failed", message=m) for d, m in results.items()}
    for d in results:  # not read for the selection
        _drop_stale(folder, spec.table_name(d))
    digest = selection_digest(chosen)
    figures["sha256"] = digest

    def tasks():
        for d in spec.ids:
            if d not in results:
                out = str(folder / spec.table_name(d))
                yield DispersionTask(
                    man, d, out, chosen, digest, settings, previous.get(d), digests.get(d)
                )

    total = len(spec.ids)
    done = len(results)

    def record(task, res) -> None:
        nonlocal done
        results[task.dispersion] = res
        if res.status != "ok":
            _drop_stale(folder, spec.table_name(task.dispersion))
        done += 1
        if progress is not None:
            what = "kept" if res.skipped else res.status
            progress(done, total, f"dispersion {task.dispersion}: {what}", "build")

    try:
        try:
            for task, res in engine.map(build_dispersion, tasks(), lost=_lost_dispersion):
                record(task, res)
        except KeyboardInterrupt:
            # What runs on the workers finishes and is recorded, so that no table is written
            # after the index; a second interrupt leaves at once.
            if progress is not None:
                progress(0, 0, _DRAINING, "note")
            for task, res in engine.drain():
                record(task, res)
            raise
    finally:
        # Interrupted or not, the index says what was built (--resume then keeps it), and
        # what an interrupted resume did not reach keeps its earlier entry.
        ordered = [
            results[d] if d in results else _unreached(d, previous.get(d), man, digest)
            for d in spec.ids
        ]
        path = _write(folder, man, spec, figures, digest, ordered)
    said.extend(_earlier_tables(folder, man, earlier))
    seconds = time.perf_counter() - t0
    notes = (*said, *engine.notes())
    return SetSummary(
        path, ordered, seconds, engine.name, engine.workers, figures, notes, kept is not None
    )


_DRAINING = (
    "interrupted: the dispersions running on the workers finish and go into index.json "
    "(interrupt again to leave at once)"
)


def _unreached(d, prev: dict | None, man: Manifest, digest: str) -> DispersionResult:
    """What the index says of a dispersion an interrupted build did not reach: its earlier
    entry (``--resume``) when that was built from this manifest and gridpoint choice, so the
    next ``--resume`` checks its table and inputs as usual and need not build it again; else
    not built."""
    if (
        prev
        and prev.get("status") == "ok"
        and prev.get("manifest_sha256") == man.sha256
        and prev.get("gridpoints_sha256", "") == digest
        and prev.get("tool_version") == __version__  # the index is stamped with this version
    ):
        return kept_result(d, prev, prev.get("inputs") or {})
    return DispersionResult(d, "failed", message="not built: the build was interrupted")


def _lost_message(task: DispersionTask, message: str) -> str:
    return message


def _lost_dispersion(task: DispersionTask, message: str) -> DispersionResult:
    return DispersionResult(task.dispersion, "failed", message=message)


def _write(folder, man, spec, figures, digest, ordered) -> Path:
    doc = {
        "format": index.FORMAT,
        "manifest": str(man.path.absolute()),
        "manifest_sha256": man.sha256,
        "tool_version": __version__,
        "nominal": spec.nominal,
        "gridpoints": figures,
        "dispersions": [_entry(r, spec, digest) for r in ordered],
        "summary": {
            "ok": sum(r.status == "ok" for r in ordered),
            "failed": sum(r.status != "ok" for r in ordered),
        },
    }
    return index.write_index(folder, doc)


def _entry(r: DispersionResult, spec, digest: str) -> dict:
    return {
        "id": r.dispersion,
        "nominal": r.dispersion == spec.nominal,
        "table": spec.table_name(r.dispersion),
        "status": r.status,
        "sha256": r.sha256,
        "inputs": r.inputs,
        "findings": r.findings,
        "message": r.message,
        "gridpoints_sha256": digest,
        "gridpoints": r.gridpoints,
    }
