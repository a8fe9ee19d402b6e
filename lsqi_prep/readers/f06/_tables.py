"""The real eigenvalue tables of an f06: parsed, pages joined, matched to the vectors."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import FortranFloatError, ReadError
from .. import EigenTable
from .._fortran import parse_float
from ._scan import _EIGTAB, _ROW, _VEC, _line_of, _lines_after, _page_context

_EIG_RTOL = 1e-5  # header and table print the same 7 digits; this allows for rounding


@dataclasses.dataclass(frozen=True)
class F06EigenTable(EigenTable):
    """An eigenvalue table as the f06 prints it: :class:`EigenTable` plus the other columns.

    Attributes
    ----------
    extraction_order : (n,) int64
    radians : (n,) float64
        Circular frequency, rad/s.
    cycles : (n,) float64
        Frequency, Hz.
    line : int
        Line of the table's first header in the file.
    """

    extraction_order: np.ndarray | None = None
    radians: np.ndarray | None = None
    cycles: np.ndarray | None = None
    line: int | None = None


def _parse_tables(buf, name: str, hits=None, vec_pos=None, vec_subcase=None) -> list[dict]:
    """Every real eigenvalue table, continuation pages merged, in file order.

    ``hits`` are the ``(byte offset, line)`` of the table headers when already known (the
    eigenvector scan finds them), ``vec_pos`` the sorted byte offsets of the eigenvector
    headers and ``vec_subcase`` their subcases; without them the buffer is searched.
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
        rows, last_pos, stop = [], m.end(), None
        heads = 0
        for start, text in _lines_after(buf, m.start()):
            last_pos = start
            mr = _ROW.match(text)
            if mr is None:
                if heads < 2 and (b"MODE" in text or b"ORDER" in text or b"NO." in text):
                    heads += 1
                    continue
                stop = (start, text)
                break
            rows.append((start, mr))
        if not rows:
            if stop is None:
                raise ReadError(
                    "eigenvalue table: expected rows after the header, found end of file "
                    "(the file is truncated)",
                    path=name,
                    line=hline,
                )
            continue  # a header with no roots
        parsed = []
        for start, mr in rows:
            lineno = _line_of(buf, start, cache)
            fields = mr.group(3).split()
            if len(fields) != 5:
                raise ReadError(
                    "eigenvalue table row: expected 7 fields (mode, extraction order, "
                    "eigenvalue, radians, cycles, generalized mass, generalized stiffness), "
                    f"found {len(fields) + 2}: {mr.group(0).decode('latin-1').strip()!r}",
                    path=name,
                    line=lineno,
                )
            vals = []
            for label, f in zip(
                ("eigenvalue", "radians", "cycles", "generalized mass", "generalized stiffness"),
                fields,
                strict=True,
            ):
                try:
                    vals.append(parse_float(f))
                except FortranFloatError:
                    raise ReadError(
                        f"eigenvalue table, {label}: expected a number, found "
                        f"{f.decode('latin-1')!r}",
                        path=name,
                        line=lineno,
                    ) from None
            parsed.append((int(mr.group(1)), int(mr.group(2)), *vals))
        first_mode = parsed[0][0]
        cont = (
            tables
            and prev_end >= 0
            and vec_between(prev_end, m.start()) is None
            and first_mode == tables[-1]["rows"][-1][0] + 1
            and tables[-1]["label"] == subcase
        )
        if cont:
            tables[-1]["rows"].extend(parsed)
        else:
            tables.append({"label": subcase, "line": hline, "pos": m.start(), "rows": parsed})
        prev_end = last_pos
    # A table printed without a SUBCASE label belongs to the vectors that follow it.
    for i, t in enumerate(tables):
        t["subcase"] = t["label"]
        if t["label"] is None:
            end = tables[i + 1]["pos"] if i + 1 < len(tables) else len(buf)
            v = vec_between(t["pos"], end)
            if v is not None:
                t["subcase"] = _page_context(buf, v)[0] if vec_subcase is None else vec_subcase[v]
    return tables


def _to_eigentable(t: dict) -> F06EigenTable:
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
    )


def _match_table(tables, subcase, mode_ids, eigs, first_pos):
    """The eigenvalue table listing every mode of the vectors with the same eigenvalues.

    Among several, one labelled with the subcase is preferred, then the last printed before the
    vectors (e.g. after residual-vector augmentation), then the first after them.
    """
    best = None
    for t in tables:
        if t["subcase"] not in (subcase, None):
            continue
        rows = {r[0]: r for r in t["rows"]}
        if not all(m in rows for m in mode_ids.tolist()):
            continue
        te = np.array([rows[m][2] for m in mode_ids.tolist()])
        known = ~np.isnan(eigs)
        scale = max(np.abs(te).max(initial=0.0), 1e-300)
        if not np.allclose(te[known], eigs[known], rtol=_EIG_RTOL, atol=1e-12 * scale):
            continue
        rank = (
            t["subcase"] == subcase,
            t["pos"] < first_pos,
            t["pos"] if t["pos"] < first_pos else -t["pos"],
        )
        if best is None or rank > best[0]:
            best = (rank, t)
    return None if best is None else best[1]
