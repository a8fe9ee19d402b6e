"""Input formats.

Each format is one module in this package that ends by calling :func:`register`.  A reader
takes a path or a text buffer and returns every mode set it holds (one per subcase); the
functions here pick the format (by ``format=``, file extension, then content sniffing) and the
subcase.

Adding a format: write ``readers/<name>.py`` with ``read(source, *, points=None)`` returning a
list of :class:`~lsqi_prep.modeset.ModeSet`, optionally ``read_eigenvalues(source)`` returning a
list of :class:`EigenTable` and ``describe(source)`` returning :class:`FileContents`, and call
``register(...)`` at the bottom; add its name to ``_MODULES``.

:func:`describe` says what any input file holds (mode sets, buckling vectors, eigenvalue tables
only, or bulk data), for ``lsqi-prep inspect``.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..errors import ReadError, SelectionError
from ..modeset import ModeSet

Source = str | os.PathLike | io.TextIOBase


@dataclasses.dataclass(frozen=True)
class EigenTable:
    """One eigenvalue table (no vectors): what a companion eigenvalue source supplies.

    Attributes
    ----------
    subcase : int or None
    mode_ids, eigenvalues, generalized_mass : (n,) arrays
    generalized_stiffness : (n,) float64 or None
    """

    subcase: int | None
    mode_ids: np.ndarray
    eigenvalues: np.ndarray
    generalized_mass: np.ndarray
    generalized_stiffness: np.ndarray | None = None


def point_filter(points) -> np.ndarray | None:
    """The sorted unique point ids of a reader's ``points=`` argument (None: keep all).

    Raises
    ------
    SelectionError
        When the ids are not integers.
    """
    if points is None:
        return None
    a = np.asarray(points if isinstance(points, np.ndarray) else list(points))
    if a.size and a.dtype.kind not in "iu":
        raise SelectionError(f"points: expected integer point ids, found dtype {a.dtype}")
    return np.unique(a.astype(np.int64).reshape(-1))


#: Relative tolerance of "the same eigenvalue" between a vector's page and a table: both print
#: 7 digits (NASTRAN-95's vector pages 6), so this allows for the rounding of either.
EIGENVALUE_RTOL = 1e-5


def same_eigenvalues(table: np.ndarray, eigenvalues: np.ndarray) -> np.ndarray:
    """Per mode: ``table`` and ``eigenvalues`` agree to print precision (NaN: not known, so
    no disagreement).  Both (n,) float64."""
    scale = max(np.abs(table[np.isfinite(table)]).max(initial=0.0), 1e-300)
    close = np.isclose(table, eigenvalues, rtol=EIGENVALUE_RTOL, atol=1e-12 * scale)
    return close | np.isnan(eigenvalues)


def matching_table(tables, subcase, mode_ids, eigenvalues, rank=None):
    """Index of the eigenvalue table of a subcase's vectors in ``tables``, or None.

    The table must list every mode of ``mode_ids`` with the eigenvalue the vectors print
    (NaN: none printed).  Among several, one labelled with the subcase is preferred, then an
    unlabelled one, then one labelled with another subcase (a superelement run prints its
    residual modes' table once, under the residual's subcase, and their vectors again under
    each superelement's; only eigenvalues tie vectors to such a table); then the one of
    highest ``rank`` (a key per table; default: the last listed).

    Parameters
    ----------
    tables : sequence of EigenTable
    subcase : int or None
    mode_ids : (n,) int
    eigenvalues : (n,) float64
    rank : sequence, optional
    """
    mode_ids = np.asarray(mode_ids)
    eigenvalues = np.asarray(eigenvalues, dtype=np.float64)
    all_known = not np.isnan(eigenvalues).any()
    best = None
    for k, t in enumerate(tables):
        tier = 2 if t.subcase == subcase else 1 if t.subcase is None else 0
        if tier == 0 and not all_known:
            continue
        pos = {int(m): i for i, m in enumerate(np.asarray(t.mode_ids).tolist())}
        if not all(int(m) in pos for m in mode_ids.tolist()):
            continue
        rows = np.array([pos[int(m)] for m in mode_ids.tolist()], dtype=np.int64)
        if not same_eigenvalues(np.asarray(t.eigenvalues)[rows], eigenvalues).all():
            continue
        key = (tier, k if rank is None else rank[k])
        if best is None or key > best[0]:
            best = (key, k)
    return None if best is None else best[1]


@dataclasses.dataclass(frozen=True)
class Reader:
    name: str
    extensions: tuple[str, ...]
    read: Callable[..., list[ModeSet]]
    read_eigenvalues: Callable[..., list[EigenTable]] | None = None
    read_contents: Callable[..., tuple] | None = None
    sniff: Callable[[str], bool] | None = None
    description: str = ""
    describe: Callable[..., FileContents] | None = None


_REGISTRY: dict[str, Reader] = {}
_MODULES = ("csv", "f06", "punch")


def register(
    name: str,
    extensions: Sequence[str],
    read: Callable[..., list[ModeSet]],
    *,
    read_eigenvalues: Callable[..., list[EigenTable]] | None = None,
    read_contents: Callable[..., tuple] | None = None,
    describe: Callable[..., FileContents] | None = None,
    sniff: Callable[[str], bool] | None = None,
    description: str = "",
) -> None:
    """Make a format known to :func:`read` (called by each reader module on import).

    ``read_contents(source, points=None) -> (sets, tables)``, where given, reads the mode sets
    and the eigenvalue tables in one pass (:func:`read_file` uses it).
    """
    _REGISTRY[name] = Reader(
        name,
        tuple(e.lower() for e in extensions),
        read,
        read_eigenvalues,
        read_contents,
        sniff,
        description,
        describe,
    )


def _load_all() -> None:
    for mod in _MODULES:
        try:
            importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as e:  # a format module not written yet
            if e.name != f"{__name__}.{mod}":
                raise


def formats() -> dict[str, Reader]:
    """The registered readers by name."""
    _load_all()
    return dict(_REGISTRY)


def _head(source: Source, n: int = 65536) -> str:
    if isinstance(source, io.TextIOBase):
        pos = source.tell()
        text = source.read(n)
        source.seek(pos)
        return text
    with open(source, "rb") as f:
        return f.read(n).decode("latin-1")


def detect_format(source: Source) -> Reader:
    """The reader for ``source``: by extension, then by content."""
    regs = formats()
    if not isinstance(source, io.TextIOBase):
        path = Path(source)
        if not path.exists():
            raise ReadError("no such file", path=path)
        if path.is_dir():
            raise ReadError("expected a file, found a directory", path=path)
        ext = path.suffix.lower().lstrip(".")
        for r in regs.values():
            if ext in r.extensions:
                return r
    head = _head(source)
    for r in regs.values():
        if r.sniff is not None and r.sniff(head):
            return r
    name = getattr(source, "name", None) if isinstance(source, io.TextIOBase) else source
    raise ReadError(
        f"unrecognised format: expected one of {sorted(regs)} (by extension "
        f"{sorted({e for r in regs.values() for e in r.extensions})} or content)",
        path=name,
    )


def _reader(source: Source, format: str | None) -> Reader:
    if format is None:
        return detect_format(source)
    regs = formats()
    if format not in regs:
        raise SelectionError(f"format: expected one of {sorted(regs)}, found {format!r}")
    return regs[format]


def read_all(source: Source, *, format: str | None = None, points=None) -> list[ModeSet]:
    """Every mode set in ``source``, one per subcase, in file order.

    Parameters
    ----------
    source : path or text buffer
    format : str, optional
        Reader name; detected when omitted.
    points : sequence of int, optional
        Keep only these point ids (readers may use it to bound memory).
    """
    reader = _reader(source, format)
    if not isinstance(source, io.TextIOBase) and not Path(source).is_file():
        raise ReadError("no such file", path=source)
    sets = reader.read(source, points=points)
    if not sets:
        raise ReadError("no real eigenvectors found", path=_name(source))
    return sets


def _name(source: Source) -> str:
    if isinstance(source, io.TextIOBase):
        return getattr(source, "name", "<stream>")
    return str(source)


def subcases_of(sets: Sequence[ModeSet]) -> list[int | None]:
    return [s.subcase for s in sets]


def pick_subcase(sets: Sequence[ModeSet], subcase: int | None, name: str) -> ModeSet:
    """The one mode set of ``subcase``; with ``subcase=None``, the only one there is."""
    if subcase is None:
        if len(sets) == 1:
            return sets[0]
        listed = ", ".join(str(s.subcase) for s in sets)
        raise SelectionError(
            f"{name}: holds {len(sets)} subcases ({listed}); choose one with --subcase "
            "(or 'subcase:' in the manifest)"
        )
    for s in sets:
        if s.subcase == subcase or (s.subcase is None and subcase == 1):
            return s
    listed = ", ".join("none (1)" if s.subcase is None else str(s.subcase) for s in sets)
    raise SelectionError(f"{name}: subcase {subcase} not found; the file holds: {listed}")


def read(
    source: Source, *, format: str | None = None, subcase: int | None = None, points=None
) -> ModeSet:
    """The mode set of one subcase of ``source`` (see :func:`read_all`)."""
    return pick_subcase(read_all(source, format=format, points=points), subcase, _name(source))


@dataclasses.dataclass(frozen=True)
class FileContents:
    """Everything an input file holds, read once.

    Attributes
    ----------
    format : str
        The reader that read it (``"bdf"`` for bulk data).
    sets : tuple of ModeSet
        One per subcase, in file order; empty for ``"eigenvalues"`` and ``"bulk"``.
    tables : tuple of EigenTable
        The eigenvalue tables printed in the file (empty where the format prints none).
    kind : str
        ``"modes"`` (mode sets), and from :func:`describe` also ``"buckling"`` (buckling
        eigenvectors: ``eigenvalues`` are load factors), ``"as-printed"`` (vectors that no one
        mode set holds, each its own one-mode set), ``"eigenvalues"`` (eigenvalue tables, no
        vectors: a companion eigenvalue source) or ``"bulk"`` (bulk data: geometry, no modes).
    note : str
        What the kind means for the user, in a sentence ("" for plain mode sets).
    path, sha256 : str
        The file as given and its digest ("" for a text buffer).
    geometry : lsqi_prep.geometry.Geometry or None
        For ``"bulk"``.
    """

    format: str
    sets: tuple
    tables: tuple
    kind: str = "modes"
    note: str = ""
    path: str = ""
    sha256: str = ""
    geometry: object = None


def read_file(source: Source, *, format: str | None = None, points=None) -> FileContents:
    """The mode sets and eigenvalue tables of ``source``, each file opened once where the
    reader can (see :func:`register`); errors as :func:`read_all`."""
    reader = _reader(source, format)
    if not isinstance(source, io.TextIOBase) and not Path(source).is_file():
        raise ReadError("no such file", path=source)
    if reader.read_contents is not None:
        sets, tables = reader.read_contents(source, points=points)
    else:
        sets = reader.read(source, points=points)
        tables = [] if reader.read_eigenvalues is None else reader.read_eigenvalues(source)
    if not sets:
        raise ReadError("no real eigenvectors found", path=_name(source))
    prov = sets[0].provenance
    sha = prov.sha256 if prov is not None else ""
    return FileContents(reader.name, tuple(sets), tuple(tables), path=_name(source), sha256=sha)


def read_eigenvalues(source: Source, *, format: str | None = None) -> list[EigenTable]:
    """Eigenvalue tables (generalized masses) of ``source``, for a companion source."""
    reader = _reader(source, format)
    if reader.read_eigenvalues is None:
        return [
            EigenTable(
                s.subcase,
                s.mode_ids,
                s.eigenvalues,
                s.generalized_mass
                if s.generalized_mass is not None
                else np.full(s.n_modes, np.nan),
                s.generalized_stiffness,
            )
            for s in reader.read(source)
        ]
    return reader.read_eigenvalues(source)


#: Extensions of Nastran bulk data (geometry), which :func:`describe` recognises.
BULK_EXTENSIONS = ("bdf", "dat", "blk", "inc", "nas", "bulk", "inp")
_BULK_CARD = re.compile(
    r"(?m)^(?:BEGIN +BULK|GRID\*?[ ,\t]|CORD2[RCS]\*?[ ,\t]|GRDSET[ ,\t]|INCLUDE[ \t])",
    re.IGNORECASE,
)


def describe(source: Source, *, format: str | None = None) -> FileContents:
    """What ``source`` holds, for ``inspect``: mode sets, buckling vectors, vectors as printed,
    eigenvalue tables only, or bulk data (see :attr:`FileContents.kind`).

    Unlike :func:`read_file` it refuses no file that holds one of these: a file of eigenvalue
    tables is a companion source, a buckling run is labelled so.

    Parameters
    ----------
    source : path or text buffer
    format : str, optional
        Reader name; detected when omitted.  A file no mode-set reader recognises is taken as
        bulk data when its extension is one of :data:`BULK_EXTENSIONS` or it holds bulk-data
        entries (GRID, CORD2x, BEGIN BULK, ...).

    Raises
    ------
    ReadError
        When the file holds none of these, or cannot be read.
    """
    try:
        reader = _reader(source, format)
    except ReadError:
        if format is None and _is_bulk(source):
            return _bulk(source)
        raise
    if reader.describe is not None:
        return reader.describe(source)
    return read_file(source, format=reader.name)


def _is_bulk(source: Source) -> bool:
    if not isinstance(source, io.TextIOBase):
        path = Path(source)
        if not path.is_file():
            return False
        if path.suffix.lower().lstrip(".") in BULK_EXTENSIONS:
            return True
    return _BULK_CARD.search(_head(source)) is not None


def _bulk(source: Source) -> FileContents:
    from ..modeset import file_sha256
    from .bdf import read_geometry

    geo = read_geometry(source)
    sha = "" if isinstance(source, io.TextIOBase) else file_sha256(source)
    frames = len(geo.frames) - 1  # the basic frame is always there
    note = (
        f"bulk data (geometry): {geo.point_ids.size} grid point(s), {frames} coordinate "
        "frame(s), no modes; it serves as a model's 'geometry:' in the manifest"
    )
    return FileContents("bdf", (), (), "bulk", note, path=_name(source), sha256=sha, geometry=geo)
