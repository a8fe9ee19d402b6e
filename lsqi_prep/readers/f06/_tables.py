"""The real eigenvalue tables of an f06: parsed, pages joined, matched to the vectors.

A table is the title ``R E A L   E I G E N V A L U E S``, a head, and one row per root:

- the head may hold a subtitle in parentheses (``(BEFORE AUGMENTATION OF RESIDUAL VECTORS)``,
  MYSTRAN's ``(subcase 1 buckling load factors)``), the two lines of column heads, blank lines
  between them and the rows (NASTRAN-95) and a NASTRAN-95 information-message box of ``*``;
- a row is the mode number, the extraction order and five numbers (eigenvalue, radians,
  cycles, generalized mass and stiffness) or, in MYSTRAN's buckling table, the eigenvalue
  alone; MYSTRAN flags a negative eigenvalue with a ``*`` after it;
- the rows end at the first other line: a page top (``1`` in column 1), a blank line, text.

A table continues over pages: the next title, with no eigenvector header between, continues it
when its first mode follows the last one and its page carries the same SUBCASE label.  A file
that ends on a table row ends inside the table (Nastran always prints more after one), which
is an error: the rest of the table is lost.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ...errors import FortranFloatError, ReadError
from .. import EigenTable, matching_table, same_eigenvalues
from .._fortran import parse_float
from ._scan import _EIGTAB, _INT, _VEC, _line_of, _lines_after, _page_context

__all__ = ["F06EigenTable", "check_rows", "match_table", "parse_tables", "to_eigentable"]

_ROW = re.compile(rb"^ *" + _INT + rb" +" + _INT + rb" +(.*?)\s*$")
_HEAD_WORDS = (b"MODE", b"ORDER", b"NO.", b"NUMBER", b"EXTRACTION", b"MASS", b"FREQUENCY")
_HEAD_LINES = 40  # at most this many lines between a title and its first row
_SHOWN = re.compile(rb"\S")
_ROOTS = re.compile(rb"NUMBER OF ROOTS FOUND \.+ +" + _INT)  # MSC's and NX's eigenvalue summary
_SUMMARY_BYTES = 4000  # how far above a table its summary may be
_FIELDS = ("eigenvalue", "radians", "cycles", "generalized mass", "generalized stiffness")
#: The fields a mode set uses, which a solver always prints finite.
_FINITE = ("eigenvalue", "generalized mass")


@dataclasses.dataclass(frozen=True)
class F06EigenTable(EigenTable):
    """An eigenvalue table as the f06 prints it: :class:`EigenTable` plus the other columns.

    Attributes
    ----------
    extraction_order : (n,) int64
    radians : (n,) float64
        Circular frequency, rad/s (NaN where the table prints none).
    cycles : (n,) float64
        Frequency, Hz (NaN where the table prints none).
    line : int
        Line of the table's first title in the file.
    subtitle : str or None
        The subtitle printed under the title, e.g. ``"BEFORE AUGMENTATION OF RESIDUAL
        VECTORS"``.
    buckling : bool
        The table lists buckling load factors (MYSTRAN's buckling table), not omega**2.
    """

    extraction_order: np.ndarray | None = None
    radians: np.ndarray | None = None
    cycles: np.ndarray | None = None
    line: int | None = None
    subtitle: str | None = None
    buckling: bool = False


def _is_head(text: bytes) -> bool:
    """A line of a table head: blank, a subtitle, column heads or a message box."""
    s = text[1:].strip()
    return (
        not s
        or (s[:1] == b"(" and s[-1:] == b")")
        or any(w in s for w in _HEAD_WORDS)
        or s[:1] == b"*"
        or (text[:1] == b"+" and s[-1:] == b"*")
    )


def _row_values(mr: re.Match, name: str, lineno: int) -> tuple:
    fields = mr.group(3).split()
    if len(fields) not in (1, 5):
        raise ReadError(
            "eigenvalue table row: expected 7 fields (mode, extraction order, eigenvalue, "
            "radians, cycles, generalized mass, generalized stiffness), found "
            f"{len(fields) + 2}: {mr.group(0).decode('latin-1').strip()!r}",
            path=name,
            line=lineno,
        )
    if fields[0][-1:] == b"*":  # MYSTRAN: a negative eigenvalue, flagged
        fields[0] = fields[0][:-1]
    vals = []
    for label, f in zip(_FIELDS, fields, strict=False):
        try:
            v = parse_float(f)
        except FortranFloatError:
            v = None
        if v is None or (label in _FINITE and not np.isfinite(v)):
            what = "a finite number" if v is not None else "a number"
            raise ReadError(
                f"eigenvalue table, mode {int(mr.group(1))}, {label}: expected {what}, found "
                f"{f.decode('latin-1')!r}",
                path=name,
                line=lineno,
            )
        vals.append(v)
    vals += [np.nan] * (5 - len(vals))
    return (int(mr.group(1)), int(mr.group(2)), *vals)


def parse_tables(buf, name: str, hits=None, vec_pos=None, vec_subcase=None) -> list[dict]:
    """Every real eigenvalue table, continuation pages merged, in file order.

    ``hits`` are the ``(byte offset, line)`` of the table titles when already known (the
    eigenvector scan finds them), ``vec_pos`` the sorted byte offsets of the eigenvector
    headers and ``vec_subcase`` their subcases; without them the buffer is searched.

    Each table is a dict: ``label`` (the SUBCASE on its page), ``subcase`` (the label or, for
    an unlabelled table, that of the vectors printed after it), ``line``, ``pos``,
    ``subtitle``, ``buckling`` and ``rows`` (mode, order, eigenvalue, radians, cycles,
    generalized mass, generalized stiffness).
    """
    if hits is None:
        cache = [0, 1]
        hits = [(m.start(), _line_of(buf, m.start(), cache)) for m in _EIGTAB.finditer(buf)]

    def vec_between(lo, hi):
        """Index of the first eigenvector header in [lo, hi), or None."""
        if vec_pos is None:
            m = _VEC.search(buf, lo, hi)
            return None if m is None else m.start()
        i = int(np.searchsorted(vec_pos, lo))
        return i if i < len(vec_pos) and vec_pos[i] < hi else None

    tables: list[dict] = []
    prev_end = -1
    for hpos, hline in hits:
        cache = [buf.rfind(b"\n", 0, hpos) + 1, hline]
        m = _EIGTAB.match(buf, hpos)
        subcase, _ = _page_context(buf, m.start())
        rows, last_pos, ended, subtitle = [], m.end(), False, None
        after = _lines_after(buf, m.start())
        for k, (start, text) in enumerate(after):
            last_pos = start
            mr = _ROW.match(text)
            if mr is not None:
                rows.append((start, mr))
                continue
            if not rows and k < _HEAD_LINES and _is_head(text):
                s = text[1:].strip()
                if subtitle is None and s[:1] == b"(" and s[-1:] == b")":
                    subtitle = s[1:-1].strip().decode("latin-1")
                continue
            ended = text.strip() != b"" or _SHOWN.search(buf, start) is not None
            if rows and text[:1] != b"1":
                _no_row_lost(after, rows[-1][1], start, text, hline, name, buf, cache)
            break
        if not rows:
            continue  # a title with no roots under it
        if not ended:
            raise ReadError(
                f"the file ends inside the eigenvalue table of line {hline} (after "
                f"{len(rows)} row(s)): expected more of the listing after it (a truncated "
                "file?)",
                path=name,
                line=_line_of(buf, rows[-1][0], cache),
            )
        lines = [_line_of(buf, start, cache) for start, _ in rows]
        parsed = [_row_values(mr, name, ln) for (_, mr), ln in zip(rows, lines, strict=True)]
        for a, b, ln in zip(parsed, parsed[1:], lines[1:], strict=False):
            if b[0] != a[0] + 1:
                raise ReadError(
                    f"eigenvalue table of line {hline}: expected mode {a[0] + 1} after mode "
                    f"{a[0]}, found mode {b[0]} (a lost or damaged row?)",
                    path=name,
                    line=ln,
                )
        short = [len(mr.group(3).split()) == 1 for _, mr in rows]
        if any(short) and not all(short):
            lineno = _line_of(buf, rows[short.index(not short[0])][0], cache)
            raise ReadError(
                "eigenvalue table row: expected the same columns as the rows above it, found "
                f"{'1' if not short[0] else '5'} number(s) after the extraction order",
                path=name,
                line=lineno,
            )
        buckling = all(short) or (subtitle is not None and "BUCKLING" in subtitle.upper())
        first_mode = parsed[0][0]
        cont = (
            tables
            and prev_end >= 0
            and vec_between(prev_end, m.start()) is None
            and first_mode == tables[-1]["rows"][-1][0] + 1
            and tables[-1]["label"] == subcase
        )
        if not cont and first_mode != 1:
            more = (
                f", or mode {tables[-1]['rows'][-1][0] + 1} continuing the table of line "
                f"{tables[-1]['line']}"
                if tables
                else ""
            )
            raise ReadError(
                f"eigenvalue table: expected its first row to be mode 1{more}, found mode "
                f"{first_mode} (a lost or damaged row or title?)",
                path=name,
                line=lines[0],
            )
        if cont:
            tables[-1]["rows"].extend(parsed)
            tables[-1]["row_lines"].extend(lines)
        else:
            roots = None
            for r in _ROOTS.finditer(buf, max(prev_end, 0, m.start() - _SUMMARY_BYTES), m.start()):
                roots = (int(r.group(1)), r.start())
            tables.append(
                {
                    "label": subcase,
                    "line": hline,
                    "pos": m.start(),
                    "rows": parsed,
                    "row_lines": lines,
                    "subtitle": subtitle,
                    "buckling": buckling,
                    "roots": roots,
                }
            )
        prev_end = last_pos
    for t in tables:
        if t["roots"] is not None and len(t["rows"]) < t["roots"][0]:
            raise ReadError(
                f"the eigenvalue table of line {t['line']} lists {len(t['rows'])} mode(s) where "
                f"the summary above it reports {t['roots'][0]} roots found: expected a row per "
                "root (a lost or damaged row?)",
                path=name,
                line=t["row_lines"][-1],
            )
    # A table printed without a SUBCASE label belongs to the vectors that follow it.
    for i, t in enumerate(tables):
        t["subcase"] = t["label"]
        if t["label"] is None:
            end = tables[i + 1]["pos"] if i + 1 < len(tables) else len(buf)
            v = vec_between(t["pos"], end)
            if v is not None:
                t["subcase"] = _page_context(buf, v)[0] if vec_subcase is None else vec_subcase[v]
    return tables


def _no_row_lost(after, last: re.Match, start, text, hline, name, buf, cache) -> None:
    """The rows of a table ended at ``text``: refuse when the next line with text is a row
    that continues them (a row damaged into other text, or a line inserted between rows)."""
    for k, (_, nxt) in enumerate(after):
        if k >= 2:
            return
        if not nxt.strip():
            continue
        mr = _ROW.match(nxt)
        if mr is not None and 0 < int(mr.group(1)) - int(last.group(1)) <= 2:
            found = text.strip().decode("latin-1")[:60]
            raise ReadError(
                f"eigenvalue table of line {hline}: expected a row (mode "
                f"{int(last.group(1)) + 1}) or the table's end, found {found!r}, and rows "
                "after it (a damaged row?)",
                path=name,
                line=_line_of(buf, start, cache),
            )
        return


def check_rows(row_lines: list[int], tables: list[dict], name: str) -> None:
    """Refuse eigenvalue-table rows that stand under no table title (a deleted or damaged
    ``R E A L   E I G E N V A L U E S`` line): ``row_lines`` are the lines that look like
    rows."""
    if not row_lines:
        return
    known = {ln for t in tables for ln in t["row_lines"]}
    lost = [ln for ln in row_lines if ln not in known]
    if lost:
        raise ReadError(
            "eigenvalue-table rows under no table title: expected 'R E A L   E I G E N V A L U "
            "E S' above them (a deleted or damaged title line?)",
            path=name,
            line=lost[0],
        )


def to_eigentable(t: dict) -> F06EigenTable:
    r = np.array([row[2:] for row in t["rows"]], dtype=np.float64).reshape(-1, 5)
    return F06EigenTable(
        subcase=t["subcase"],
        mode_ids=np.array([row[0] for row in t["rows"]], dtype=np.int64),
        eigenvalues=r[:, 0],
        generalized_mass=r[:, 3],
        generalized_stiffness=r[:, 4],
        extraction_order=np.array([row[1] for row in t["rows"]], dtype=np.int64),
        radians=r[:, 1],
        cycles=r[:, 2],
        line=t["line"],
        subtitle=t["subtitle"],
        buckling=t["buckling"],
    )


def match_table(tables, subcase, mode_ids, eigs, first_pos, name, vectors=()):
    """The eigenvalue table of a subcase's vectors: ``(table or None, error or None)``.

    The table is :func:`lsqi_prep.readers.matching_table`'s, ties broken by printing order:
    the last printed before the vectors (e.g. after residual-vector augmentation), then the
    first after them.

    When none lists them all, but a table of the subcase (or an unlabelled one) lists most of
    them as the vectors print them, the file disagrees with itself (a damaged mode number or
    eigenvalue, or lost rows): the error names the first mode that differs.  ``vectors`` are
    the vectors' records (``mode``, ``line``), for that message.
    """
    views = [to_eigentable(t) for t in tables]
    rank = [(t["pos"] < first_pos, t["pos"] if t["pos"] < first_pos else -t["pos"]) for t in tables]
    k = matching_table(views, subcase, mode_ids, eigs, rank)
    if k is not None:
        return tables[k], None
    near = None
    mode_list = mode_ids.tolist()
    for t in tables:
        if t["subcase"] not in (subcase, None):
            continue
        rows = {r[0]: r for r in t["rows"]}
        listed = np.array([m in rows for m in mode_list], dtype=bool)
        te = np.array([rows[m][2] if m in rows else np.nan for m in mode_list])
        ok = listed & same_eigenvalues(np.where(listed, te, 0.0), eigs)
        if 2 * int(ok.sum()) >= ok.size and (near is None or ok.sum() > near[0]):
            near = (int(ok.sum()), t, int(np.argmin(ok)), te)
    if near is None:
        return None, None
    _, t, j, te = near
    line = vectors[j]["line"] if vectors else None
    mode = mode_list[j]
    found = f"lists no mode {mode}" if np.isnan(te[j]) else f"lists mode {mode} at {te[j]:.6E}"
    printed = "" if np.isnan(eigs[j]) else f"EIGENVALUE = {eigs[j]:.6E} on its page, but "
    return None, ReadError(
        f"eigenvector {mode}: {printed}the eigenvalue table of line {t['line']} (which agrees "
        f"with the other vectors) {found}; expected every vector in its table (a damaged mode "
        "number or eigenvalue?)",
        path=name,
        line=line,
    )
