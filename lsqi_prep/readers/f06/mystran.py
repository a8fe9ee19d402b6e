"""MYSTRAN's printed eigenvectors: the open-source Nastran's own f06 layout.

MYSTRAN prints every output table of a mode under ``OUTPUT FOR EIGENVECTOR n`` (after ``OUTPUT
FOR SUBCASE n`` in newer versions), then the title line, a coordinate-system note and two lines
of column heads::

     OUTPUT FOR EIGENVECTOR        1
     BAR WITH 4 ELEMENTS
     ...
                                   E I G E N V E C T O R
                            (in global coordinate system at each grid)
           GRID     COORD      T1            T2            T3            R1  ...
                     SYS
              1        0  0.0           0.0           3.964108E+00  0.0  ...
                         ------------- ------------- -------------  ...
     MAX (for output set):    ...

A point line is the grid id, its output coordinate system and six numbers; the rows end at the
line of dashes.  The vector pages print no eigenvalue: it comes from the eigenvalue table
(:mod:`._tables` reads MYSTRAN's, with its ``*`` flags on negative eigenvalues).  Lines may be
long (300 characters and more) and hold bytes that are not UTF-8; the bytes are read as such.

MYSTRAN files are small next to the MSC and NX runs the block scanner is built for, so this
reader goes line by line.
"""

from __future__ import annotations

import re

import numpy as np

from ...errors import FortranFloatError, ReadError
from .._fortran import parse_float
from ._scan import _INT, _line_of
from ._vectors import F06Vector

__all__ = ["is_mystran", "read_vectors"]

_OUTPUT = re.compile(rb"(?m)^ OUTPUT FOR EIGENVECTOR +" + _INT + rb" *\r?$")
_SUBCASE = re.compile(rb"^ OUTPUT FOR SUBCASE +" + _INT)
_TITLE = b"E I G E N V E C T O R"
_SPACED = re.compile(rb"^ +[A-Z](?: {1,3}[A-Z])+ *$")  # a title in spaced capitals
_COLUMNS = re.compile(rb"^ +GRID +COORD +T1 +T2 +T3 +R1 +R2 +R3")
_POINT = re.compile(rb"^ +" + _INT + rb" +(-?\d{1,18}) +(\S.*?)\s*$")
_HEAD = 8  # lines from OUTPUT FOR EIGENVECTOR to the column heads, at most
_G = np.array(["G"], dtype="<U1")


def is_mystran(buf) -> bool:
    """Whether ``buf`` holds MYSTRAN eigenvector tables."""
    m = _OUTPUT.search(buf)
    return m is not None and buf.find(_TITLE, m.end()) >= 0


def _lines(buf, pos: int):
    """``(start, text)`` of the lines from the one after ``pos``."""
    p = buf.find(b"\n", pos)
    while p >= 0:
        start = p + 1
        p = buf.find(b"\n", start)
        yield start, bytes(buf[start : len(buf) if p < 0 else p]).rstrip(b"\r")


def _subcase(buf, pos: int) -> int | None:
    """The ``OUTPUT FOR SUBCASE n`` on one of the two lines above ``pos``, if any."""
    start = buf.rfind(b"\n", 0, pos)
    for _ in range(2):
        if start <= 0:
            return None
        prev = buf.rfind(b"\n", 0, start) + 1
        m = _SUBCASE.match(bytes(buf[prev:start]))
        if m:
            return int(m.group(1))
        start = prev - 1
    return None


def read_vectors(buf, name: str, keep: np.ndarray | None) -> list[F06Vector]:
    """Every MYSTRAN eigenvector, one record per (subcase, mode), chunks joined in file order.

    ``keep`` are the point ids to keep (None: all).  Eigenvalues are not on these pages: each
    record's ``eigenvalue`` is None.
    """
    cache = [0, 1]
    found: dict = {}
    for m in _OUTPUT.finditer(buf):
        lines = _lines(buf, m.start())
        title, heads = None, False
        for k, (_, text) in enumerate(lines):
            if k >= _HEAD:
                break
            if _SPACED.match(text):
                title = text.strip()
                break
            if _COLUMNS.match(text):
                heads = True
                break
        line = _line_of(buf, m.start(), cache)
        if title != _TITLE:
            import difflib  # here: only a section under another title needs it

            letters = bytes(c for c in title or b"" if 65 <= c <= 90)
            damaged = difflib.SequenceMatcher(None, b"EIGENVECTOR", letters).ratio() >= 0.85
            if not damaged and not (title is None and heads):
                continue  # another table of this mode (SPC forces, grid point forces, ...)
            found = "no title" if title is None else repr(title.decode("latin-1"))
            raise ReadError(
                f"MYSTRAN output for eigenvector {int(m.group(1))}: expected the title 'E I G "
                f"E N V E C T O R' or another table's above its column heads, found {found} "
                "(a deleted or damaged title line?)",
                path=name,
                line=line,
            )
        for k, (_, text) in enumerate(lines):
            if _COLUMNS.match(text):
                break
            if k >= _HEAD:
                raise ReadError(
                    "MYSTRAN eigenvector: expected the column heads ('GRID     COORD      T1 "
                    "...') under its title",
                    path=name,
                    line=line,
                )
        pids, vals = [], []
        for start, text in lines:
            if text.strip() in (b"SYS", b""):
                if pids or not text.strip():
                    break
                continue
            p = _POINT.match(text)
            if p is None:
                break
            fields = p.group(3).split()
            lineno = _line_of(buf, start, cache)
            if len(fields) != 6:
                raise ReadError(
                    f"MYSTRAN eigenvector, grid {int(p.group(1))}: expected 6 numbers (T1 to "
                    f"R3), found {len(fields)}",
                    path=name,
                    line=lineno,
                )
            try:
                vals.append([parse_float(f) for f in fields])
            except FortranFloatError as e:
                raise ReadError(
                    f"MYSTRAN eigenvector, grid {int(p.group(1))}: {e}", path=name, line=lineno
                ) from None
            pids.append((int(p.group(1)), lineno))
        if not pids:
            raise ReadError(
                f"MYSTRAN eigenvector {int(m.group(1))}: expected point lines under its column "
                "heads, found none (a truncated table?)",
                path=name,
                line=line,
            )
        key = (_subcase(buf, m.start()), int(m.group(1)))
        found.setdefault(key, {"line": line, "pos": m.start(), "rows": []})["rows"] += zip(
            pids, vals, strict=True
        )
    return [_record(key, rec, name, keep) for key, rec in found.items()]


def _record(key, rec, name, keep) -> F06Vector:
    seen: dict = {}
    for (pid, lineno), v in rec["rows"]:
        if pid in seen and seen[pid][1] != v:
            raise ReadError(
                f"MYSTRAN eigenvector {key[1]}: grid {pid} printed twice with different values "
                f"(first on line {seen[pid][0]}); expected each point once",
                path=name,
                line=lineno,
            )
        seen.setdefault(pid, (lineno, v))
    pids = np.array(list(seen), dtype=np.int64)
    vals = np.array([v for _, v in seen.values()], dtype=np.float64).reshape(-1, 6)
    if keep is not None:
        sel = np.isin(pids, keep)
        pids, vals = pids[sel], vals[sel]
    dofs = np.stack((np.repeat(pids, 6), np.tile(np.arange(1, 7), pids.size)), axis=1)
    return F06Vector(
        subcase=key[0],
        mode=key[1],
        eigenvalue=None,
        line=rec["line"],
        dofs=dofs,
        values=vals.reshape(-1),
        dof_types=np.repeat(_G, dofs.shape[0]),
        pos=rec["pos"],
    )
