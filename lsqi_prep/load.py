"""Reading a manifest's input files, each once, and preparing its models.

:func:`read_model_files` opens a model's source, companion eigenvalue source and geometry once
each and keeps what they hold (:class:`ModelFiles`); :func:`load_models` does that for every
model of a manifest and prepares each one (:func:`lsqi_prep.prepare.prepare_model`) with the
choices the manifest makes for it.  :func:`prepare_in_order` is that preparation over models
in flight order (``modes: {track: true}`` follows the previous model of the same segment);
build, pick and check all load through here, so a file is never read twice by one command and
every command prepares a model the same way.

A geometry deck that several models share (every dispersion of a dispersed set, or flight
times of one vehicle) is parsed once per process: :func:`read_deck` keeps the last decks it
parsed and hands one back only while every file it was read from (the deck and its INCLUDEs)
has the same SHA-256 (hashing runs some hundred times faster than parsing the bulk data).
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from .geometry import Geometry
from .manifest import Manifest, ModelSpec
from .modeset import ModeSet, file_sha256
from .prepare import FitRegion, PreparedModel, prepare_model
from .readers import pick_subcase, read_eigenvalues, read_file
from .readers.bdf import read_geometry
from .segments import starts_segment

#: ``progress(i, n, what)``: called before each step of a long job.
Progress = Callable[[int, int, str], None]


@dataclasses.dataclass(frozen=True, eq=False)
class ModelFiles:
    """What one model's input files hold, as read.

    Attributes
    ----------
    spec : ModelSpec
    format : str
        The source's reader.
    sets : tuple of ModeSet
        Every subcase of the source, as read (no normalization).
    tables : tuple of EigenTable
        The eigenvalue tables printed in the source.
    companion : tuple of EigenTable or None
        The tables of ``spec.eigenvalues`` (None when the spec names none).
    geometry : Geometry or None
        From ``spec.geometry``.
    """

    spec: ModelSpec
    format: str
    sets: tuple
    tables: tuple
    companion: tuple | None
    geometry: Geometry | None

    def modes(self, points=None) -> ModeSet:
        """The subcase the spec asks for (the only one when it names none); with ``points``
        only those points of it, as a reader filter would keep (so files read whole for
        checking prepare exactly as the build's filtered reads do)."""
        ms = pick_subcase(self.sets, self.spec.subcase, str(self.spec.source))
        if points is not None:
            ms = ms.restrict(ms.dofs[np.isin(ms.dofs[:, 0], np.asarray(points, np.int64))])
        return ms

    def point_ids(self, points=None) -> np.ndarray:
        """The points of :meth:`modes` (without copying its shapes)."""
        ids = pick_subcase(self.sets, self.spec.subcase, str(self.spec.source)).point_ids
        return ids if points is None else ids[np.isin(ids, np.asarray(points, np.int64))]

    def prepare(self, man: Manifest, points=None, reference=None) -> PreparedModel:
        """The prepared model with the manifest's choices for it (see
        :func:`lsqi_prep.prepare.prepare_model`); ``reference``: the previous model's selected
        modes, for tracking."""
        name = self.spec.name
        return prepare_model(
            self.spec,
            self.modes(points),
            man.modes_for(name),
            companion=self.companion,
            geometry=self.geometry,
            length_scale=man.length_scale,
            region=fit_region(man, name),
            reference=reference,
        )


def fit_region(man: Manifest, name: str) -> FitRegion:
    """Where model ``name``'s fit looks: its gridpoint pool and the manifest's components."""
    return FitRegion(tuple(man.components), man.gridpoints_for(name).pool())


def fit_rows(man: Manifest, pm: PreparedModel) -> PreparedModel:
    """``pm`` with only the rows its fit can use (:func:`fit_region`: the pool's points, the
    manifest's components): all that a gridpoint selection reads of a model's shapes."""
    ms = pm.modes
    return dataclasses.replace(
        pm, modes=ms.restrict(ms.dofs[fit_region(man, pm.spec.name).rows(ms)])
    )


#: Grid points of the parsed decks :func:`read_deck` keeps (the oldest are let go beyond it).
DECK_POINTS = 1_000_000


class _Decks:
    """Parsed geometry decks by resolved path (each knows the digests of the files it was
    read from, :attr:`~lsqi_prep.geometry.Geometry.sha256`); at most :data:`DECK_POINTS`
    grid points in all, least recently used let go first.  Safe across threads (a Dask
    worker may run tasks on several)."""

    def __init__(self, max_points: int):
        self.max_points = max_points
        self._kept: OrderedDict = OrderedDict()  # resolved path -> Geometry
        self._lock = threading.Lock()

    def read(self, path) -> Geometry:
        key = str(Path(path).resolve())
        with self._lock:
            kept = self._kept.get(key)
        if kept is not None and all(
            _digest(f) == d for f, d in zip(kept.files, kept.sha256, strict=True)
        ):
            with self._lock:
                if key in self._kept:
                    self._kept.move_to_end(key)
            return kept
        geometry = read_geometry(path)
        if geometry.point_ids.size <= self.max_points:
            with self._lock:
                self._kept[key] = geometry
                self._kept.move_to_end(key)
                while sum(g.point_ids.size for g in self._kept.values()) > self.max_points:
                    self._kept.popitem(last=False)
        return geometry


def _digest(path) -> str | None:
    """SHA-256 of the file, None when it cannot be read (then it matches no kept deck)."""
    try:
        return file_sha256(path)
    except OSError:
        return None


_DECKS = _Decks(DECK_POINTS)


def read_deck(path) -> Geometry:
    """The geometry of the deck at ``path`` (:func:`lsqi_prep.readers.bdf.read_geometry`),
    parsed once while its files stay the same (see the module docstring).

    Raises
    ------
    ReadError
        From the reader, naming the file and line.
    """
    return _DECKS.read(path)


def read_model_files(spec: ModelSpec, points=None) -> ModelFiles:
    """Read a model's source, companion eigenvalues and geometry, each once.

    Parameters
    ----------
    spec : ModelSpec
    points : sequence of int, optional
        Keep only these points of the source (a reader filter bounding memory).

    Raises
    ------
    ReadError, SelectionError
        From the readers, naming the file and line.
    """
    contents = read_file(spec.source, format=spec.format, points=points)
    companion = None
    if spec.eigenvalues is not None:
        companion = tuple(read_eigenvalues(spec.eigenvalues))
    geometry = None if spec.geometry is None else read_deck(spec.geometry)
    return ModelFiles(spec, contents.format, contents.sets, contents.tables, companion, geometry)


def prepare_in_order(
    man: Manifest, files: Iterable[ModelFiles], points=None
) -> Iterator[PreparedModel]:
    """Prepare ``man``'s models in flight order, one at a time.

    Parameters
    ----------
    man : Manifest
    files : iterable of ModelFiles
        In the manifest's order (read lazily, so only one model's full files are held).
    points : sequence of int, optional
        The points to keep (the manifest's :meth:`~lsqi_prep.manifest.Manifest.reader_filter`).

    Yields
    ------
    PreparedModel
        With ``modes: {track: true}`` each model follows the last model of its segment that
        has the same mode selection (a model with its own ``modes`` does not interrupt the
        chain); the first model of a segment (:func:`lsqi_prep.segments.starts_segment`)
        selects afresh.
    """
    last: dict = {}  # mode selection -> the last model of this segment selected by it
    before = None
    for i, mf in enumerate(files):
        sel = man.modes_for(mf.spec.name)
        here = mf.point_ids(points)
        if before is None or starts_segment(man, i, before, here):
            last.clear()
        pm = mf.prepare(man, points, last.get(sel) if sel.track else None)
        last[sel] = pm.modes
        before = here
        yield pm


_POOL = object()


def load_models(
    man: Manifest, progress: Progress | None = None, points=_POOL
) -> list[PreparedModel]:
    """Every model of ``man`` read and prepared, in flight-time order.

    Parameters
    ----------
    man : Manifest
    progress : callable, optional
    points : sequence of int or None, optional
        The points to read (None: every point); default the points the manifest's gridpoints
        can use (:meth:`~lsqi_prep.manifest.Manifest.reader_filter`).
    """
    if points is _POOL:
        points = man.reader_filter()

    def files():
        for i, spec in enumerate(man.models):
            if progress:
                progress(i + 1, len(man.models), f"reading {spec.name} ({spec.source.name})")
            yield read_model_files(spec, points)

    return list(prepare_in_order(man, files(), points))
