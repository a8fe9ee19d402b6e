"""Nastran printed output (``.f06``): real eigenvalue and eigenvector tables.

What is read
------------
``R E A L   E I G E N V E C T O R   N O .  n`` tables, as MSC and NX/Simcenter Nastran print
them: one line per point in fixed columns (point id in columns 1-14, type in column 21, six
15-column fields from column 27), headers repeated on every page a vector runs over (the pages
continue the same vector), scalar and extra points packed several to a line (consecutive ids),
blank fields for absent components, Fortran reals without an exponent letter.  The subcase of a
vector is the ``SUBCASE n`` of the label line on its page (``None`` when none is printed).

``R E A L   E I G E N V A L U E S`` tables (mode, extraction order, eigenvalue, radians, cycles,
generalized mass and stiffness), continued over pages; a file may hold several (e.g. before and
after residual-vector augmentation); each subcase takes the one whose modes and eigenvalues match
its vectors.  Complex eigenvector tables are ignored next to real ones and refused on their own.

Also read: NASTRAN-95 listings (vector headers over their scalar-point tables; the HARMONIC
table printed again under the same header is skipped), a mode printed in several parts over
disjoint points (joined), MYSTRAN's layout (:mod:`.mystran`; eigenvalues from its table), and
buckling eigenvectors, which :func:`read` refuses as a mode set unless ``buckling=True``.  A file
with eigenvalue tables and no vectors is refused as a mode set, its tables read whole by
:func:`read_eigenvalues` (a companion eigenvalue source).  What the reader refuses in files
that contradict themselves is listed in :mod:`._vectors`.

How
---
The file is memory-mapped (:class:`..._input.MappedInput`, its SHA-256 computed meanwhile on a
second thread) and read in one pass by three parts, one module each:

- :mod:`._scan`, the block scanner: numpy classifies every line of a 2 MB block at once, finds
  the headers and their page context, gives each point line to its header and converts the
  fields (with ``points=`` only those of the points kept);
- :mod:`._tables`, the eigenvalue tables, joined over pages and matched to the vectors;
- :mod:`._vectors`, the assembly: headers into vectors, vectors into one mode set per subcase,
  written into the mode-shape matrix from the blocks' arrays, and the checks of the vectors
  against each other and against their table.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ...errors import PointSetError, ReadError, listed
from ...modeset import ModeSet, Provenance
from .. import FileContents, point_filter, register
from .._input import MappedInput
from . import mystran
from ._scan import _CPLX, _NONE, _line_of, _Scan
from ._tables import F06EigenTable, check_rows, parse_tables, to_eigentable
from ._vectors import F06Vector, _Rows, assemble, assemble_vectors, join_headers

__all__ = [
    "F06EigenTable",
    "F06Vector",
    "PointSetError",
    "describe",
    "read",
    "read_as_printed",
    "read_contents",
    "read_eigenvalues",
    "read_vectors",
]


@dataclasses.dataclass
class _Found:
    """One pass over an f06: its vectors (as rows of the block scan, or MYSTRAN's records)
    and its eigenvalue tables (dicts of :func:`._tables.parse_tables`)."""

    name: str
    tables: list
    scan: _Scan | None = None
    rows: _Rows | None = None
    mystran: list | None = None

    @property
    def n_vectors(self) -> int:
        if self.rows is not None:
            return len(self.rows.vecs)
        return len(self.mystran or ())


def _find(inp: MappedInput, points) -> _Found:
    keep = point_filter(points)
    scan = _Scan(inp.buf, inp.name, keep).run()
    chunks, vecs = join_headers(scan)
    if vecs or not mystran.is_mystran(inp.buf):
        subs = [None if x == _NONE else int(x) for x in scan.h_sub.tolist()]
        tables = parse_tables(inp.buf, inp.name, scan.eigtab, scan.h_pos, subs)
        check_rows(scan.table_rows, tables, inp.name)
        rows = _Rows(scan, chunks, vecs) if vecs else None
        return _Found(inp.name, tables, scan=scan, rows=rows)
    tables = parse_tables(inp.buf, inp.name, scan.eigtab, np.empty(0, np.int64), [])
    check_rows(scan.table_rows, tables, inp.name)
    vectors = mystran.read_vectors(inp.buf, inp.name, keep)
    return _Found(inp.name, tables, scan=scan, mystran=vectors)


def _no_vectors(inp: MappedInput, found: _Found) -> ReadError:
    """Why a file with no real eigenvectors cannot be read as a mode set."""
    if found.tables:
        n = sum(len(t["rows"]) for t in found.tables)
        return ReadError(
            f"no eigenvectors: the file prints eigenvalue tables only ({len(found.tables)} "
            f"table(s), {n} row(s), from line {found.tables[0]['line']}); it is no mode set, "
            "but it can serve as the companion eigenvalue source ('eigenvalues:' in the "
            "manifest) of the same run's punch file",
            path=inp.name,
        )
    m = _CPLX.search(inp.buf)
    if m is not None:
        return ReadError(
            "only complex eigenvectors (SOL 107/110 'C O M P L E X   E I G E N V E C T O R') "
            "in the file; expected real eigenvectors ('R E A L   E I G E N V E C T O R   N O "
            ".'); complex modes are not supported",
            path=inp.name,
            line=_line_of(inp.buf, m.start(), [0, 1]),
        )
    return ReadError(
        "no real eigenvector table and no eigenvalue table found (expected 'R E A L   E I G E "
        "N V E C T O R   N O .' headers, which DISP(PRINT)=ALL in the case control prints)",
        path=inp.name,
    )


_ENDS = (b"END OF JOB", b">> MYSTRAN END")  # how a run's listing ends
_TAIL = 1 << 21  # bytes at the end of a file searched for them


def _cut(inp: MappedInput, found: _Found) -> int | None:
    """The last line with text when the file does not end as a run's listing does."""
    tail = max(0, len(inp.buf) - _TAIL)
    if any(inp.buf.rfind(e, tail) >= 0 for e in _ENDS):
        return None
    return found.scan.last_line


def _sets(inp: MappedInput, found: _Found, prov: Provenance, buckling: bool) -> list[ModeSet]:
    cut = _cut(inp, found)
    if found.rows is not None:
        return assemble(found.rows, found.tables, inp.name, prov, buckling=buckling, cut=cut)
    return assemble_vectors(found.mystran, found.tables, inp.name, prov, buckling=buckling, cut=cut)


def read(source, *, points=None, buckling: bool = False) -> list[ModeSet]:
    """Read the real eigenvectors of an f06 file, one mode set per subcase.

    Parameters
    ----------
    source : path or text buffer
    points : sequence of int, optional
        Keep only these point ids (scalar points of a packed line individually); the other
        points' fields are not converted and not stored.
    buckling : bool
        Return buckling eigenvectors too (their ``eigenvalues`` are the load factors); by
        default they are refused, being no mode set for transitions.

    Returns
    -------
    sets : list of ModeSet
        In order of first appearance of each subcase.  ``eigenvalues`` are those printed above
        each vector (or, where none is, in the table), in (rad/s)**2; ``generalized_mass`` and
        ``generalized_stiffness`` come from the matching eigenvalue table (``None`` when there
        is none; NaN for a mass printed as 0.0); ``normalization`` is ``'mass'`` when those
        masses are all 1 to print precision, else ``'max'``, ``'unknown'`` when nothing tells.

    Raises
    ------
    ReadError
        Naming the file and line, for every contradiction the file holds (see
        :mod:`._vectors`), a field that is not a number, a file of eigenvalue tables or of
        complex eigenvectors only; :class:`~lsqi_prep.errors.PointSetError` for modes over
        different points, :class:`~lsqi_prep.errors.BucklingError` for buckling vectors.
    """
    with MappedInput(source) as inp:
        found = _find(inp, points)
        if not found.n_vectors:
            raise _no_vectors(inp, found)
        return _sets(inp, found, Provenance(inp.name, inp.sha256, "f06"), buckling)


def read_contents(source, *, points=None) -> tuple[list[ModeSet], list[F06EigenTable]]:
    """:func:`read` and :func:`read_eigenvalues` in one pass over the file."""
    with MappedInput(source) as inp:
        found = _find(inp, points)
        if not found.n_vectors:
            raise _no_vectors(inp, found)
        sets = _sets(inp, found, Provenance(inp.name, inp.sha256, "f06"), False)
    return sets, [to_eigentable(t) for t in found.tables]


def read_eigenvalues(source) -> list[F06EigenTable]:
    """The real eigenvalue tables of an f06 file.

    Parameters
    ----------
    source : path or text buffer

    Returns
    -------
    tables : list of F06EigenTable
        In file order, pages of one table merged.  ``subcase`` is the label printed on the
        table's page or, when none is, that of the eigenvectors printed after it.
    """
    with MappedInput(source, sha=False) as inp:
        found = _find(inp, ())  # no point kept: the vectors' fields are not converted
    return [to_eigentable(t) for t in found.tables]


def read_vectors(source, *, points=None) -> list[F06Vector]:
    """Every real eigenvector as printed, one record per (subcase, mode), in file order.

    Unlike :func:`read` this does not require the modes of a subcase to share their points;
    it is meant for inspecting a file that :func:`read` refuses.  MYSTRAN vectors, printed
    without eigenvalues, carry those of the eigenvalue table.

    Parameters
    ----------
    source : path or text buffer
    points : sequence of int, optional
        Keep only these point ids.

    Raises
    ------
    ReadError
        As :func:`read`, except for points differing between modes and buckling.
    """
    with MappedInput(source, sha=False) as inp:
        found = _find(inp, points)
        if not found.n_vectors:
            raise _no_vectors(inp, found)
    if found.rows is not None:
        return [found.rows.vector(v)[0] for v in range(found.n_vectors)]
    return [_table_eigenvalue(v, found.tables) for v in found.mystran]


def _table_eigenvalue(vec: F06Vector, tables: list) -> F06Vector:
    """``vec`` with the eigenvalue of the mode in the table of its subcase (or the only one)."""
    for t in tables:
        if t["subcase"] in (vec.subcase, None) or len(tables) == 1:
            for r in t["rows"]:
                if r[0] == vec.mode:
                    return dataclasses.replace(vec, eigenvalue=r[2], buckling=t["buckling"])
    return vec


def read_as_printed(source) -> list[ModeSet]:
    """Every real eigenvector as its own one-mode :class:`ModeSet`, exactly as printed.

    For writing out a file whose modes :func:`read` cannot join into one mode set (a
    :class:`PointSetError`): each mode keeps its own points and point types.  Eigenvalues are
    those printed above each vector; no generalized masses are attached (``normalization``
    ``'unknown'``), since the eigenvalue table of such a file cannot be trusted to match.

    Raises
    ------
    ReadError
        As :func:`read_vectors`.
    """
    with MappedInput(source) as inp:
        found = _find(inp, None)
        if not found.n_vectors:
            raise _no_vectors(inp, found)
        prov = Provenance(inp.name, inp.sha256, "f06")
    return _as_printed(found, prov)


def _as_printed(found: _Found, prov: Provenance) -> list[ModeSet]:
    if found.rows is not None:
        vectors = [found.rows.vector(v)[0] for v in range(found.n_vectors)]
    else:
        vectors = [_table_eigenvalue(v, found.tables) for v in found.mystran]
    out = []
    for vec in vectors:
        pts, first = np.unique(vec.dofs[:, 0], return_index=True)
        order = np.argsort(first, kind="stable")
        eig = np.nan if vec.eigenvalue is None else vec.eigenvalue
        out.append(
            ModeSet(
                point_ids=pts[order],
                point_types=vec.dof_types[first[order]],
                dofs=vec.dofs,
                shapes=vec.values.reshape(-1, 1),
                mode_ids=np.array([vec.mode], dtype=np.int64),
                eigenvalues=np.array([eig]),
                subcase=vec.subcase,
                provenance=prov,
            )
        )
    return out


def describe(source) -> FileContents:
    """What an f06 holds, for ``inspect``: its mode sets (buckling ones labelled so), its
    vectors as printed when no one mode set holds them (kind ``"as-printed"``), or its
    eigenvalue tables alone; with every table.

    Raises
    ------
    ReadError
        As :func:`read`, for a file that holds neither real eigenvectors nor eigenvalue
        tables, or contradicts itself.
    """
    with MappedInput(source) as inp:
        found = _find(inp, None)
        if not found.n_vectors and not found.tables:
            raise _no_vectors(inp, found)
        prov = Provenance(inp.name, inp.sha256, "f06")
        try:
            sets = _sets(inp, found, prov, True) if found.n_vectors else []
        except PointSetError as e:
            note = (
                f"{e}; each vector shown as printed, with its own points: no mode set (a build "
                "refuses this file)"
            )
            sets = _as_printed(found, prov)
            tables = tuple(to_eigentable(t) for t in found.tables)
            return FileContents(
                "f06", tuple(sets), tables, "as-printed", note, prov.path, prov.sha256
            )
    tables = tuple(to_eigentable(t) for t in found.tables)
    if not sets:
        n = sum(t.mode_ids.size for t in tables)
        note = (
            f"eigenvalue tables only ({len(tables)} table(s), {n} row(s)), no vectors: no mode "
            "set, but it can serve as the companion eigenvalue source ('eigenvalues:' in the "
            "manifest) of the same run's punch file"
        )
        return FileContents("f06", (), tables, "eigenvalues", note, prov.path, prov.sha256)
    buck = _buckling_subcases(found)
    if buck:
        note = (
            f"buckling eigenvectors (subcase(s) {listed(buck)}): the eigenvalues are load "
            "factors, not omega^2; no mode set for transitions"
        )
        return FileContents("f06", tuple(sets), tables, "buckling", note, prov.path, prov.sha256)
    return FileContents("f06", tuple(sets), tables, "modes", "", prov.path, prov.sha256)


def _buckling_subcases(found: _Found) -> list:
    if found.rows is not None:
        subs = {v["subcase"] for v in found.rows.vecs if v["buckling"]}
    else:
        subs = {v.subcase for v in found.mystran if _table_eigenvalue(v, found.tables).buckling}
    return ["none" if s is None else s for s in sorted(subs, key=lambda s: (s is not None, s))]


def _sniff(head: str) -> bool:
    return (
        "R E A L   E I G E N" in head
        or "N A S T R A N" in head
        or "E X E C U T I V E   C O N T R O L" in head
        or "MYSTRAN" in head
        or bool(re.search(r"(?m)^1 .*(NASTRAN|Nastran).*PAGE +\d+", head))
    )


register(
    "f06",
    ("f06",),
    read,
    read_eigenvalues=read_eigenvalues,
    read_contents=read_contents,
    describe=describe,
    sniff=_sniff,
    description="Nastran printed output (real eigenvalues and eigenvectors)",
)
