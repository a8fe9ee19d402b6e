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

How
---
The file is memory-mapped (:class:`..._input.MappedInput`, its SHA-256 computed meanwhile on a
second thread) and read in one pass by three parts, one module each:

- :mod:`._scan`, the block scanner: numpy classifies every line of a 2 MB block at once, finds
  the headers and their page context, gives each point line to its header and converts the
  fields (with ``points=`` only those of the points kept);
- :mod:`._tables`, the eigenvalue tables, joined over pages and matched to the vectors;
- :mod:`._vectors`, the assembly: headers into vectors, vectors into one mode set per subcase,
  written into the mode-shape matrix from the blocks' arrays.
"""

from __future__ import annotations

import re

import numpy as np

from ...errors import PointSetError, ReadError
from ...modeset import ModeSet, Provenance, file_sha256
from .. import register
from .._input import MappedInput
from ._scan import _CPLX, _NONE, _line_of, _Scan
from ._tables import F06EigenTable, _parse_tables, _to_eigentable
from ._vectors import F06Vector, _assemble, _Rows, _vectors

__all__ = [
    "F06EigenTable",
    "F06Vector",
    "PointSetError",
    "read",
    "read_as_printed",
    "read_eigenvalues",
    "read_vectors",
]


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
        return [_to_eigentable(t) for t in _parse_tables(inp.buf, inp.name)]


def read(source, *, points=None) -> list[ModeSet]:
    """Read the real eigenvectors of an f06 file, one mode set per subcase.

    Parameters
    ----------
    source : path or text buffer
    points : sequence of int, optional
        Keep only these point ids (scalar points of a packed line individually); the other
        points' fields are not converted and not stored.

    Returns
    -------
    sets : list of ModeSet
        In order of first appearance of each subcase.  ``eigenvalues`` are those printed above
        each vector, in (rad/s)**2; ``generalized_mass`` and ``generalized_stiffness`` come from
        the matching eigenvalue table (``None`` when there is none); ``normalization`` is
        ``'mass'`` when those masses are all 1 to print precision, else ``'max'`` (see
        :func:`_normalization`), ``'unknown'`` when nothing tells.

    Raises
    ------
    ReadError
        Naming the file and line: a header with no point lines after it (truncated table), a
        field that is not a number, a mode whose points differ from the other modes of its
        subcase, a mode printed twice, only complex eigenvectors in the file.
    """
    with MappedInput(source) as inp:
        scan, rows = _scan_vectors(inp, points)
        tables = _parse_tables(
            inp.buf,
            inp.name,
            scan.eigtab,
            scan.h_pos,
            [None if x == _NONE else int(x) for x in scan.h_sub.tolist()],
        )
        prov = Provenance(inp.name, inp.sha256, "f06")
    return _assemble(rows, tables, prov.path, prov)


def read_vectors(source, *, points=None) -> list[F06Vector]:
    """Every real eigenvector as printed, one record per (subcase, mode), in file order.

    Unlike :func:`read` this does not require the modes of a subcase to share their points;
    it is meant for inspecting a file that :func:`read` refuses.

    Parameters
    ----------
    source : path or text buffer
    points : sequence of int, optional
        Keep only these point ids.

    Raises
    ------
    ReadError
        As :func:`read`, except for points differing between modes.
    """
    with MappedInput(source, sha=False) as inp:
        _, rows = _scan_vectors(inp, points)
    return [rows.vector(v)[0] for v in range(len(rows.vecs))]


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
    path = None if hasattr(source, "read") else str(source)
    sha = file_sha256(path) if path is not None else ""
    prov = Provenance(path if path is not None else "<stream>", sha, "f06")
    out = []
    for vec in read_vectors(source):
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


def _scan_vectors(inp: MappedInput, points) -> tuple[_Scan, _Rows]:
    keep = None
    if points is not None:
        keep = np.unique(np.asarray(list(points), dtype=np.int64))
    scan = _Scan(inp.buf, inp.name, keep).run()
    if not scan.h_pos.size:
        m = _CPLX.search(inp.buf)
        if m is not None:
            line = _line_of(inp.buf, m.start(), [0, 1])
            raise ReadError(
                "only complex eigenvectors (SOL 107/110 'C O M P L E X   E I G E N V E C T "
                "O R') in the file; expected real eigenvectors ('R E A L   E I G E N V E C "
                "T O R   N O .'); complex modes are not supported",
                path=inp.name,
                line=line,
            )
        raise ReadError(
            "no real eigenvector table found (expected 'R E A L   E I G E N V E C T O R   "
            "N O .' headers; request them with DISP(PRINT)=ALL in the case control)",
            path=inp.name,
        )
    return scan, _Rows(scan, _vectors(scan))


def _sniff(head: str) -> bool:
    return (
        "R E A L   E I G E N" in head
        or "N A S T R A N" in head
        or "E X E C U T I V E   C O N T R O L" in head
        or bool(re.search(r"(?m)^1 .*(NASTRAN|Nastran).*PAGE +\d+", head))
    )


register(
    "f06",
    ("f06",),
    read,
    read_eigenvalues=read_eigenvalues,
    sniff=_sniff,
    description="Nastran printed output (real eigenvalues and eigenvectors)",
)
