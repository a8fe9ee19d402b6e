"""Vector assembly of the f06 reader: headers into vectors, vectors into mode sets.

Pages and chunks
----------------
Consecutive headers of one (subcase, mode) are the pages of one *chunk*.  A mode printed again
later is a further chunk of the same vector (MSC flutter runs print every vector over the
structural grids, then again, same mode number, over the aerodynamic grids): chunks are
joined, and a point printed in two of them must carry the same values in both.  A header whose
column heads are NASTRAN-95's ``HARMONIC   POINT-ID`` (fluid harmonics, printed after the
scalar-point table of the same vector) is not part of the vector.

What is refused
---------------
Every way the printed tables can contradict themselves is an error naming the line: point
lines that no header owns and that stand under no other table's title (a deleted or damaged
header line), a header with no point lines, pages or chunks of one vector with different
eigenvalues, a point printed twice with different values, modes of one subcase over different
points (:class:`~lsqi_prep.errors.PointSetError`), vectors with and without a SUBCASE label in
one file, a vector whose eigenvalue disagrees with the table that lists the others, and a file
that ends inside the vectors while the eigenvalue table lists further modes with generalized
masses.  Buckling eigenvectors (their headers print no ``CYCLES =``, NASTRAN-95's no ``CYCLIC
FREQUENCY``; their eigenvalues are load factors) are not a mode set for transitions
(:class:`~lsqi_prep.errors.BucklingError`) unless asked for.  A generalized mass printed as
0.0 for a mode that has a vector (NASTRAN-95 buckling runs) is taken as not given (NaN), never
as a mass.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import BucklingError, PointSetError, ReadError, listed
from ...modeset import ModeSet, Provenance
from ._scan import (
    _BAND,
    _G,
    _HARM,
    _NONE,
    _PTID,
    _TYPE_INDEX,
    _TYPE_NAMES,
    _lines_after,
    _Scan,
    echoed_subcases,
    orphan_error,
    page_lines,
)
from ._tables import match_table


def _harmonic(buf, pos: int) -> bool:
    """Whether the header at ``pos`` heads a HARMONIC table: its column heads (the first
    line with text after it) are NASTRAN-95's ``HARMONIC   POINT-ID``, not ``POINT ID.``."""
    for k, (_, text) in enumerate(_lines_after(buf, pos)):
        if text.strip():
            return _HARM.search(text) is not None
        if k >= 3:
            return False
    return False


def _buckling(buf, pos: int) -> bool:
    """Whether the header at ``pos`` is a buckling one: normal modes print ``CYCLES =`` on the
    header line (MSC, NX) or ``(CYCLIC FREQUENCY = ...)`` on the EIGENVALUE line above
    (NASTRAN-95); buckling runs print only the eigenvalue (a load factor)."""
    lines = page_lines(buf, pos)
    return not any(b"CYCLES" in t or b"CYCLIC FREQUENCY" in t for t in lines)


def join_headers(scan: _Scan) -> tuple[list[dict], list[dict]]:
    """Headers into chunks (runs of pages) and chunks into vectors, with their checks.

    Returns ``(chunks, vectors)``: per chunk ``subcase, mode, eigenvalue, line, pos, pages``;
    per vector the same of its first chunk, ``chunks`` (their indices) and ``buckling``.
    Sets ``scan.hdr2vec`` (the chunk of each header, -1 for a harmonic one).
    """
    n = scan.h_pos.size
    counts = np.zeros(n, dtype=np.int64)
    for own, cnt in scan.counts:
        counts[own] += cnt
    sub, mode, eig, line = scan.h_sub, scan.h_mode, scan.h_eig, scan.h_line
    errors: list[tuple[int, ReadError]] = []  # (line, error): the first in the file is raised
    for pos, ln in scan.orphans:
        err = orphan_error(scan.buf, scan.name, pos, ln)
        if err is not None:
            errors.append((ln, err))
            break
    # A harmonic table owns no point lines (its rows have another layout): only headers
    # that own none are looked at.
    harmonic = np.zeros(n, dtype=bool)
    for i in np.flatnonzero(counts == 0).tolist():
        harmonic[i] = _harmonic(scan.buf, int(scan.h_pos[i]))
    live = np.flatnonzero(~harmonic)
    new = np.ones(live.size, dtype=bool)
    new[1:] = (sub[live][1:] != sub[live][:-1]) | (mode[live][1:] != mode[live][:-1])
    cid = np.cumsum(new) - 1
    hdr2chunk = np.full(n, -1, dtype=np.int64)
    hdr2chunk[live] = cid
    fh = live[new]  # the first header of each chunk
    fe = eig[fh][cid]  # ... and its eigenvalue, per live header
    empty = live[counts[live] == 0]
    if empty.size:
        i = int(empty[0])
        nxt = next(
            (
                t
                for _, t in _lines_after(scan.buf, int(scan.h_pos[i]))
                if t.strip() and not _PTID.search(t)
            ),
            None,
        )
        found = "end of file" if nxt is None else repr(nxt.strip().decode("latin-1")[:60])
        errors.append(
            (
                int(line[i]),
                ReadError(
                    f"eigenvector {mode[i]}: expected point lines after the header, found {found} "
                    "(a truncated table?)",
                    path=scan.name,
                    line=int(line[i]),
                ),
            )
        )
    e_live = eig[live]
    bad = np.flatnonzero(~np.isnan(e_live) & ~np.isnan(fe) & (e_live != fe))
    if bad.size:
        i = int(live[bad[0]])
        first = int(fh[cid[bad[0]]])
        errors.append(
            (
                int(line[i]),
                ReadError(
                    f"eigenvector {mode[i]}: page header gives EIGENVALUE = {float(eig[i])!r}, "
                    f"expected {float(eig[first])!r} as on line {line[first]}",
                    path=scan.name,
                    line=int(line[i]),
                ),
            )
        )
    chunks: list[dict] = []
    vectors: list[dict] = []
    seen: dict = {}
    pages = np.diff(np.append(np.flatnonzero(new), live.size))
    for k, i in enumerate(fh.tolist()):
        sc = None if sub[i] == _NONE else int(sub[i])
        ev = None if np.isnan(eig[i]) else float(eig[i])
        chunk = {
            "subcase": sc,
            "mode": int(mode[i]),
            "eigenvalue": ev,
            "line": int(line[i]),
            "pos": int(scan.h_pos[i]),
            "pages": int(pages[k]),
        }
        chunks.append(chunk)
        key = (sc, int(mode[i]))
        if key in seen:
            vec = vectors[seen[key]]
            if ev != vec["eigenvalue"]:
                errors.append(
                    (
                        chunk["line"],
                        ReadError(
                            f"{_which(chunk)}: printed again with EIGENVALUE = {ev!r}, expected "
                            f"{vec['eigenvalue']!r} as on line {vec['line']} (one mode printed "
                            "in parts has one eigenvalue)",
                            path=scan.name,
                            line=chunk["line"],
                        ),
                    )
                )
            vec["chunks"].append(k)
            continue
        seen[key] = len(vectors)
        vectors.append({**chunk, "chunks": [k], "buckling": _buckling(scan.buf, chunk["pos"])})
    labelled = [v["subcase"] is not None for v in vectors]
    if any(labelled) and not all(labelled):
        odd = vectors[labelled.index(not labelled[0])]
        ref = vectors[0]
        if odd["subcase"] is None:
            what = f"eigenvector {odd['mode']} has no SUBCASE label on its page"
        else:
            what = f"{_which(odd)} has a SUBCASE label"
        errors.append(
            (
                odd["line"],
                ReadError(
                    f"{what}, where {_which(ref)} (line {ref['line']}) "
                    f"{'has one' if labelled[0] else 'has none'}: expected every vector of a "
                    "run labelled alike (a damaged label line?)",
                    path=scan.name,
                    line=odd["line"],
                ),
            )
        )
    if errors:
        raise min(errors, key=lambda t: t[0])[1]
    scan.hdr2vec = hdr2chunk
    return chunks, vectors


def _vector_dofs(pid, ptype, vals, present, keep):
    """DOFs ((n, 2) int64), values, per-DOF point types and the (rows, 6) selection of one
    vector's rows."""
    is_g = (ptype == _G)[:, None]
    dof_pid = np.where(is_g, pid[:, None], pid[:, None] + np.arange(6))
    dof_comp = np.where(is_g, np.arange(1, 7), 0)
    sel = present
    if keep is not None:
        sel = present & np.isin(dof_pid, keep)
    types = np.broadcast_to(ptype[:, None], sel.shape)[sel]
    return np.stack((dof_pid[sel], dof_comp[sel]), axis=1), vals[sel], types, sel


@dataclasses.dataclass(frozen=True, eq=False)
class F06Vector:
    """One printed real eigenvector, its pages joined.

    Attributes
    ----------
    subcase : int or None
    mode : int
        Mode number as printed in the header.
    eigenvalue : float or None
        ``EIGENVALUE =`` above the header, (rad/s)**2.
    line : int
        Line of the first header.
    dofs : (n_dof, 2) int64
        ``(point, component)``; component 0 for scalar and extra points.
    values : (n_dof,) float64
    dof_types : (n_dof,) <U1
        Point type of each DOF (``G``, ``S``, ``E``).
    pos : int
        Byte offset of the first header in the file.
    buckling : bool
        A buckling eigenvector: ``eigenvalue`` is a load factor, not omega**2.
    """

    subcase: int | None
    mode: int
    eigenvalue: float | None
    line: int
    dofs: np.ndarray
    values: np.ndarray
    dof_types: np.ndarray
    pos: int = 0
    buckling: bool = False

    @property
    def point_ids(self) -> np.ndarray:
        """(n_points,) int64, in print order."""
        _, first = np.unique(self.dofs[:, 0], return_index=True)
        return self.dofs[np.sort(first), 0]


class _Rows:
    """The data rows of all chunks, in file order, and the rows of each vector."""

    def __init__(self, scan: _Scan, chunks: list[dict], vecs: list[dict]):
        if scan.parts:
            (own, self.pid, self.ptype, self.present, self.lineno) = (
                np.concatenate([p[i] for p in scan.parts]) for i in (0, 1, 2, 4, 5)
            )
        else:
            own = self.pid = self.lineno = np.empty(0, np.int64)
            self.ptype = np.empty(0, np.uint8)
            self.present = np.empty((0, 6), bool)
        # The values stay in the blocks' arrays (no copy of the largest array): part k holds
        # rows part_start[k] to part_start[k + 1].
        self.parts = [p[3] for p in scan.parts]
        self.part_start = np.cumsum([0] + [len(p) for p in self.parts])
        scan.parts = []
        chunk_of_row = scan.hdr2vec[own] if own.size else own
        self.bounds = np.searchsorted(chunk_of_row, np.arange(len(chunks) + 1))
        self.scan, self.chunks, self.vecs = scan, chunks, vecs

    def _slices(self, v: int) -> list[slice]:
        return [slice(int(self.bounds[c]), int(self.bounds[c + 1])) for c in self.vecs[v]["chunks"]]

    def span(self, v: int) -> slice | None:
        """The rows of vector ``v`` when it is one chunk (else None)."""
        (s, *more) = self._slices(v)
        return None if more else s

    def pieces(self, start: int, stop: int):
        """Yield ``(offset, values (k, 6))`` covering rows ``start`` to ``stop``."""
        k = int(np.searchsorted(self.part_start, start, side="right")) - 1
        while start < stop:
            p0 = int(self.part_start[k])
            take = min(stop, int(self.part_start[k + 1])) - start
            yield start, self.parts[k][start - p0 : start - p0 + take]
            start += take
            k += 1

    def values(self, r: slice) -> np.ndarray:
        """(rows, 6) values of rows ``r``."""
        out = [x for _, x in self.pieces(r.start, r.stop)]
        return np.concatenate(out) if out else np.empty((0, 6))

    def vector(self, v: int) -> tuple[F06Vector, np.ndarray | None]:
        """Vector ``v`` as an :class:`F06Vector`, and its rows' selection (rows, 6) when its
        DOFs are those of its rows in order (one chunk, no point printed twice), else None."""
        vec, sl = self.vecs[v], self._slices(v)

        def gather(a):
            return a[sl[0]] if len(sl) == 1 else np.concatenate([a[s] for s in sl])

        pid, ptype, lineno = gather(self.pid), gather(self.ptype), gather(self.lineno)
        vals = self.values(sl[0]) if len(sl) == 1 else np.concatenate([self.values(s) for s in sl])
        dofs, x, types, sel = _vector_dofs(pid, ptype, vals, gather(self.present), self.scan.keep)
        key = dofs[:, 0] * 8 + dofs[:, 1]
        simple = len(sl) == 1
        if not np.all(key[1:] > key[:-1]) and np.unique(key).size != key.size:
            dofs, x, types = self._once(vec, key, dofs, x, types, lineno[np.nonzero(sel)[0]])
            simple = False
        out = F06Vector(
            vec["subcase"],
            vec["mode"],
            vec["eigenvalue"],
            vec["line"],
            dofs,
            x,
            _TYPE_NAMES[_TYPE_INDEX[types]],
            vec["pos"],
            vec["buckling"],
        )
        return out, (sel if simple else None)

    def _once(self, vec, key, dofs, x, types, dof_line):
        """Each DOF once: a point printed twice (in two chunks, or on two pages) must carry the
        same values both times; the first printing is kept."""
        order = np.argsort(key, kind="stable")
        ks = key[order]
        again = np.flatnonzero(ks[1:] == ks[:-1]) + 1  # positions in ``order`` of repeats
        first = order[np.searchsorted(ks, ks[again])]
        dup = order[again]
        differ = x[dup] != x[first]
        if differ.any():
            i = int(np.argmax(differ))
            p, c = dofs[dup[i]]
            comp = "" if c == 0 else f", component {('T1', 'T2', 'T3', 'R1', 'R2', 'R3')[c - 1]}"
            raise ReadError(
                f"{_which(vec)}: point {p} printed twice with different values "
                f"({float(x[first[i]])!r} on line {dof_line[first[i]]}, {float(x[dup[i]])!r} "
                f"here{comp}); expected each point "
                "once, or the same values where a mode is printed in parts",
                path=self.scan.name,
                line=int(dof_line[dup[i]]),
            )
        keep = np.ones(key.size, dtype=bool)
        keep[dup] = False
        return dofs[keep], x[keep], types[keep]

    def same_rows(self, v: int, ref: int) -> bool:
        """Whether vector ``v`` prints the same points, types and fields as ``ref``, both as
        one chunk."""
        a, b = self.span(v), self.span(ref)
        return (
            a is not None
            and b is not None
            and a.stop - a.start == b.stop - b.start
            and np.array_equal(self.pid[a], self.pid[b])
            and np.array_equal(self.ptype[a], self.ptype[b])
            and np.array_equal(self.present[a], self.present[b])
        )


def _fill(shapes: np.ndarray, rows: _Rows, columns: list[tuple[int, int]]):
    """Write the values of whole vectors into their columns, a band of rows at a time: each
    vector's band is copied into one row of a small buffer (contiguous copies), and the buffer
    is written into the band of ``shapes`` transposed, in one assignment."""
    if not columns:
        return
    n = shapes.shape[0] // 6
    cols = [j for j, _ in columns]
    whole = cols == list(range(shapes.shape[1]))
    buf = np.empty((len(columns), 6 * min(_BAND, n)))
    for b0 in range(0, n, _BAND):
        b1 = min(b0 + _BAND, n)
        t = buf[:, : 6 * (b1 - b0)]
        for i, (_, first) in enumerate(columns):
            for at, x in rows.pieces(first + b0, first + b1):
                k = at - first - b0
                t[i, 6 * k : 6 * (k + len(x))] = x.reshape(-1)
        if whole:
            shapes[6 * b0 : 6 * b1] = t.T
        else:
            shapes[6 * b0 : 6 * b1, cols] = t.T


def _point_diff(ref: F06Vector, vec: F06Vector) -> tuple[str, str]:
    """How the points of ``vec`` differ from those of ``ref``, and what that suggests."""
    rp, vp = np.unique(ref.dofs[:, 0]), np.unique(vec.dofs[:, 0])
    rk = ref.dofs[:, 0] * 8 + ref.dofs[:, 1]
    vk = vec.dofs[:, 0] * 8 + vec.dofs[:, 1]
    odd = np.union1d(np.setdiff1d(rk, vk), np.setdiff1d(vk, rk)) // 8
    changed = np.intersect1d(np.intersect1d(rp, vp), odd)
    missing, extra = np.setdiff1d(rp, vp), np.setdiff1d(vp, rp)
    parts = [f"{_point_list(missing)} missing", f"{_point_list(extra)} extra"]

    def type_of(v, pts):
        i = np.searchsorted(v.dofs[:, 0], pts, sorter=np.argsort(v.dofs[:, 0], kind="stable"))
        return v.dof_types[np.argsort(v.dofs[:, 0], kind="stable")[i]]

    retyped = changed[type_of(ref, changed) != type_of(vec, changed)] if changed.size else changed
    if retyped.size:
        rt, vt = type_of(ref, retyped[:8]), type_of(vec, retyped[:8])
        shown = ", ".join(
            f"{p} ({a} in mode {ref.mode}, {b} here)"
            for p, a, b in zip(retyped[:8].tolist(), rt, vt, strict=True)
        )
        more = f" and {retyped.size - 8} more" if retyped.size > 8 else ""
        parts.append(f"{retyped.size} point(s) of another type: {shown}{more}")
    other = np.setdiff1d(changed, retyped)
    if other.size:
        parts.append(f"{_point_list(other)} with other components")
    if retyped.size:
        hint = "a point's type is fixed by the model: was the file edited, or joined from runs?"
    elif missing.size and not extra.size and not other.size:
        hint = "a truncated table?"
    else:
        hint = "printed with another point set or output request?"
    return ", ".join(parts), hint


def assemble(
    rows: _Rows, tables: list[dict], name: str, prov: Provenance, *, buckling=False, cut=None
) -> list[ModeSet]:
    """One mode set per subcase, in order of first appearance.

    ``cut`` is the line of the file's last line with text when the file does not end as a
    run's listing does (no ``END OF JOB``): the vectors of the modes its tables list with
    generalized masses must then all be there (see :func:`finish`), and so must those of a
    table printed after the last vector or labelled with a subcase that has no vector.
    """
    order: dict = {}
    for v, vec in enumerate(rows.vecs):
        order.setdefault(vec["subcase"], []).append(v)
    out = []
    for subcase, members in order.items():
        ref, ref_sel = rows.vector(members[0])
        all_sel = ref_sel is not None and bool(ref_sel.all())
        rkey = None
        shapes = np.empty((ref.dofs.shape[0], len(members)))
        fast = []  # (column, first row) of the modes printed as the first, every field kept
        for j, v in enumerate(members):
            if all_sel and rows.same_rows(v, members[0]):
                fast.append((j, rows.span(v).start))
                continue
            if j == 0:
                shapes[:, 0] = ref.values
                continue
            if ref_sel is not None and rows.same_rows(v, members[0]):
                shapes[:, j] = rows.values(rows.span(v))[ref_sel]
                continue
            vec, _ = rows.vector(v)
            if rkey is None:
                rkey = ref.dofs[:, 0] * 8 + ref.dofs[:, 1]
            shapes[:, j] = _follow(ref, rkey, vec, name)
        _fill(shapes, rows, fast)
        vecs = [rows.vecs[v] for v in members]
        out.append(
            finish(subcase, ref, shapes, vecs, tables, name, prov, buckling=buckling, cut=cut)
        )
    if cut is not None:
        last = max(v["pos"] for v in rows.vecs)
        subcases = {v["subcase"] for v in rows.vecs}
        for t in tables:
            if not any(r[5] != 0.0 for r in t["rows"]):
                continue  # no root with a vector
            if t["pos"] > last:
                where = f"after the eigenvalue table of line {t['line']}, before its vectors"
            elif t["label"] is not None and t["label"] not in subcases:
                where = (
                    f"and its eigenvalue table of line {t['line']} (subcase {t['label']}) lists "
                    "modes with masses whose vectors are not in the file"
                )
            else:
                continue
            raise ReadError(
                f"the file ends at line {cut} with no END OF JOB, {where}: expected them (a "
                "truncated file?)",
                path=name,
                line=cut,
            )
        _later_subcases(rows.scan.buf, subcases, name, cut)
    return out


def _later_subcases(buf, subcases: set, name: str, cut: int) -> None:
    """Refuse a file cut short before subcases its case control echo lists after the first
    one that has vectors (statics subcases before it have none; superelement runs print the
    subcases in another order)."""
    echoed = echoed_subcases(buf)
    have = [i for i, sc in enumerate(echoed) if sc in subcases]
    later = [sc for sc in echoed[have[0] + 1 :] if sc not in subcases] if have else []
    if later:
        raise ReadError(
            f"the file ends at line {cut} with no END OF JOB, without the vectors of subcase(s) "
            f"{listed(later)} of its case control: expected them (a truncated file?)",
            path=name,
            line=cut,
        )


def assemble_vectors(vectors: list[F06Vector], tables, name, prov, *, buckling=False, cut=None):
    """:func:`assemble` for vectors read by another layout (MYSTRAN), one record each."""
    order: dict = {}
    for vec in vectors:
        order.setdefault(vec.subcase, []).append(vec)
    out = []
    for subcase, members in order.items():
        ref = members[0]
        rkey = ref.dofs[:, 0] * 8 + ref.dofs[:, 1]
        shapes = np.empty((ref.dofs.shape[0], len(members)))
        for j, vec in enumerate(members):
            shapes[:, j] = _follow(ref, rkey, vec, name)
        recs = [
            {
                "subcase": v.subcase,
                "mode": v.mode,
                "eigenvalue": v.eigenvalue,
                "line": v.line,
                "pos": v.pos,
                "buckling": v.buckling,
            }
            for v in members
        ]
        out.append(
            finish(subcase, ref, shapes, recs, tables, name, prov, buckling=buckling, cut=cut)
        )
    return out


def _follow(ref: F06Vector, rkey: np.ndarray, vec: F06Vector, name: str) -> np.ndarray:
    """The values of ``vec`` in the DOF order of ``ref`` (same points, same types)."""
    key = vec.dofs[:, 0] * 8 + vec.dofs[:, 1]
    if key.size == rkey.size and np.array_equal(key, rkey):
        return vec.values
    if key.size != rkey.size or np.setxor1d(key, rkey).size:
        diff, hint = _point_diff(ref, vec)
        raise PointSetError(
            f"{_which(vec)}: points differ from mode {ref.mode} (line {ref.line}): {diff}; "
            f"expected the same points, of the same types, in every mode of a subcase ({hint})",
            path=name,
            line=vec.line,
        )
    srt = np.argsort(key)  # same points in another order: follow the first mode's
    return vec.values[srt[np.searchsorted(key, rkey, sorter=srt)]]


def finish(subcase, ref, shapes, vecs, tables, name, prov, *, buckling=False, cut=None):
    """The mode set of one subcase from its shapes: eigenvalues, the matching table's
    generalized masses, the checks against the table, the kind of the vectors.

    ``cut``: the line the file ends on when it does not end as a run's listing does; modes
    that the table lists with a generalized mass and no vector were then cut off.
    """
    mode_ids = np.array([v["mode"] for v in vecs], dtype=np.int64)
    eigs = np.array([np.nan if v["eigenvalue"] is None else v["eigenvalue"] for v in vecs])
    table, err = match_table(tables, subcase, mode_ids, eigs, ref.pos, name, vecs)
    if err is not None:
        raise err
    kinds = {v["buckling"] for v in vecs}
    if len(kinds) > 1:
        odd = next(v for v in vecs if v["buckling"] != vecs[0]["buckling"])
        raise ReadError(
            f"{_which(odd)}: its header {'lacks' if odd['buckling'] else 'has'} the 'CYCLES =' "
            f"of eigenvector {vecs[0]['mode']}'s (line {vecs[0]['line']}); expected the vectors "
            "of a subcase printed alike (normal modes print it, buckling runs do not)",
            path=name,
            line=odd["line"],
        )
    is_buckling = vecs[0]["buckling"] or (table is not None and table["buckling"])
    gm = gk = None
    if table is not None:
        trows = {r[0]: r for r in table["rows"]}
        gm = np.array([trows[m][5] for m in mode_ids.tolist()])
        gk = np.array([trows[m][6] for m in mode_ids.tolist()])
        eigs = np.where(np.isnan(eigs), [trows[m][2] for m in mode_ids.tolist()], eigs)
        # A generalized mass printed as 0.0 next to a vector is one not computed (NASTRAN-95
        # buckling runs), never a mass.
        zero = gm == 0.0
        gm, gk = np.where(zero, np.nan, gm), np.where(zero, np.nan, gk)
        if np.isnan(gm).all():
            gm = gk = None
        if cut is not None:
            _cut_off(table, mode_ids, name, cut)
    if np.isnan(eigs).any():
        vec = vecs[int(np.argmax(np.isnan(eigs)))]
        raise ReadError(
            f"{_which(vec)}: no 'EIGENVALUE =' above the header and no eigenvalue table "
            "lists this mode; expected one of them",
            path=name,
            line=vec["line"],
        )
    if is_buckling and not buckling:
        sc = "" if subcase is None else f"subcase {subcase}: "
        raise BucklingError(
            f"{sc}buckling eigenvectors (eigenvalues {listed(eigs.tolist(), 4)} are load "
            f"factors, not omega^2; eigenvector {vecs[0]['mode']}'s header prints no "
            "frequency): not a mode set for elastic model transitions (`lsqi-prep inspect` "
            "shows them)",
            path=name,
            line=vecs[0]["line"],
        )
    dofs = ref.dofs
    _, first = np.unique(dofs[:, 0], return_index=True)
    first = np.sort(first)
    return ModeSet(
        point_ids=dofs[first, 0],
        point_types=ref.dof_types[first],
        dofs=dofs,
        shapes=shapes,
        mode_ids=mode_ids,
        eigenvalues=eigs,
        generalized_mass=gm,
        generalized_stiffness=gk,
        subcase=subcase,
        normalization=_normalization(gm, shapes),
        provenance=prov,
    )


def _cut_off(table, mode_ids, name, line):
    """Refuse a file cut short: it does not end as a run's listing does, and its table lists
    modes with generalized masses (the roots that have vectors) that have none."""
    have = set(mode_ids.tolist())
    lost = [r[0] for r in table["rows"] if r[0] not in have and r[5] != 0.0]
    if lost:
        raise ReadError(
            f"the file ends at line {line} with no END OF JOB, without the vectors of "
            f"{len(lost)} mode(s) that the eigenvalue table of line {table['line']} lists with "
            f"generalized masses ({listed(lost)}): expected them (a truncated file?)",
            path=name,
            line=line,
        )


def _which(vec) -> str:
    """'subcase S, eigenvector M' of a vector record or dict."""
    get = vec.get if isinstance(vec, dict) else (lambda k: getattr(vec, k))
    sc = "" if get("subcase") is None else f"subcase {get('subcase')}, "
    return f"{sc}eigenvector {get('mode')}"


def _point_list(pts: np.ndarray) -> str:
    return f"{pts.size} point(s) [{listed(pts)}]" if pts.size else "no points"


def _normalization(gm, shapes) -> str:
    """'mass' when every generalized mass prints as 1; 'max' when they differ from 1, or,
    without them, when every vector's largest magnitude prints as 1 (NORM=MAX)."""
    if gm is not None and not np.isnan(gm).any():
        return "mass" if np.all(np.abs(gm - 1.0) <= 1e-4) else "max"
    if shapes.size and np.all(np.abs(np.abs(shapes).max(axis=0) - 1.0) <= 1e-6):
        return "max"
    return "unknown"
