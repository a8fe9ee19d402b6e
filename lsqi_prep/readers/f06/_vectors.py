"""Vector assembly of the f06 reader: headers joined into vectors, vectors into mode sets."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import PointSetError, ReadError
from ...modeset import ModeSet, Provenance
from ._scan import _BAND, _G, _NONE, _PTID, _TYPE_INDEX, _TYPE_NAMES, _lines_after, _Scan
from ._tables import _match_table


def _vectors(scan: _Scan) -> list[dict]:
    """Headers merged into vectors: consecutive headers of one (subcase, mode) are pages."""
    n = scan.h_pos.size
    counts = np.zeros(n, dtype=np.int64)
    for own, cnt in scan.counts:
        counts[own] += cnt
    sub, mode, eig, line = scan.h_sub, scan.h_mode, scan.h_eig, scan.h_line
    new = np.ones(n, dtype=bool)
    new[1:] = (sub[1:] != sub[:-1]) | (mode[1:] != mode[:-1])
    vid = np.cumsum(new) - 1
    fh = np.flatnonzero(new)
    fe = eig[fh][vid]
    errors = []  # (header index, error): the first in the file is raised
    empty = np.flatnonzero(counts == 0)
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
                i,
                ReadError(
                    f"eigenvector {mode[i]}: expected point lines after the header, found {found} "
                    "(a truncated table?)",
                    path=scan.name,
                    line=int(line[i]),
                ),
            )
        )
    bad = np.flatnonzero(~np.isnan(eig) & ~np.isnan(fe) & (eig != fe))
    if bad.size:
        i = int(bad[0])
        first = int(fh[vid[i]])
        errors.append(
            (
                i,
                ReadError(
                    f"eigenvector {mode[i]}: page header gives EIGENVALUE = {float(eig[i])!r}, "
                    f"expected {float(fe[i])!r} as on line {line[first]}",
                    path=scan.name,
                    line=int(line[i]),
                ),
            )
        )
    vecs: list[dict] = []
    seen: dict = {}
    pages = np.diff(np.append(fh, n))
    for k, i in enumerate(fh.tolist()):
        sc = None if sub[i] == _NONE else int(sub[i])
        key = (sc, int(mode[i]))
        if key in seen:
            label = "" if sc is None else f"subcase {sc}, "
            errors.append(
                (
                    i,
                    ReadError(
                        f"{label}eigenvector {mode[i]}: printed a second time (first on line "
                        f"{vecs[seen[key]]['line']}); expected each mode once per subcase",
                        path=scan.name,
                        line=int(line[i]),
                    ),
                )
            )
            break
        seen[key] = k
        vecs.append(
            {
                "key": key,
                "subcase": sc,
                "mode": int(mode[i]),
                "eigenvalue": None if np.isnan(eig[i]) else float(eig[i]),
                "line": int(line[i]),
                "pos": int(scan.h_pos[i]),
                "pages": int(pages[k]),
            }
        )
    if errors:
        raise min(errors, key=lambda t: t[0])[1]
    scan.hdr2vec = vid
    return vecs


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
    """

    subcase: int | None
    mode: int
    eigenvalue: float | None
    line: int
    dofs: np.ndarray
    values: np.ndarray
    dof_types: np.ndarray
    pos: int = 0

    @property
    def point_ids(self) -> np.ndarray:
        """(n_points,) int64, in print order."""
        _, first = np.unique(self.dofs[:, 0], return_index=True)
        return self.dofs[np.sort(first), 0]


class _Rows:
    """The data rows of all vectors, in file order, and the row range of each vector."""

    def __init__(self, scan: _Scan, vecs: list[dict]):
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
        vec_of_row = scan.hdr2vec[own] if own.size else own
        self.bounds = np.searchsorted(vec_of_row, np.arange(len(vecs) + 1))
        self.scan, self.vecs = scan, vecs

    def span(self, v: int) -> slice:
        return slice(int(self.bounds[v]), int(self.bounds[v + 1]))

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

    def vector(self, v: int) -> tuple[F06Vector, np.ndarray]:
        """Vector ``v`` as an :class:`F06Vector`, and its rows' selection (rows, 6)."""
        vec, r = self.vecs[v], self.span(v)
        pid, ptype = self.pid[r], self.ptype[r]
        dofs, x, types, sel = _vector_dofs(
            pid, ptype, self.values(r), self.present[r], self.scan.keep
        )
        key = dofs[:, 0] * 8 + dofs[:, 1]
        if not np.all(key[1:] > key[:-1]) and np.unique(key).size != key.size:
            srt = np.sort(key)
            p = int(srt[np.flatnonzero(np.diff(srt) == 0)[0]]) // 8
            span = np.where(ptype == _G, 1, 6)
            rows = np.flatnonzero((pid <= p) & (p < pid + span))
            line = int(self.lineno[r][rows[-1]]) if rows.size else vec["line"]
            raise ReadError(
                f"{_which(vec)}: point {p} printed twice in one vector; expected each point once",
                path=self.scan.name,
                line=line,
            )
        return F06Vector(
            vec["subcase"],
            vec["mode"],
            vec["eigenvalue"],
            vec["line"],
            dofs,
            x,
            _TYPE_NAMES[_TYPE_INDEX[types]],
            vec["pos"],
        ), sel

    def same_rows(self, v: int, ref: int) -> bool:
        """Whether vector ``v`` prints the same points, types and fields as ``ref``."""
        a, b = self.span(v), self.span(ref)
        return (
            a.stop - a.start == b.stop - b.start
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


def _assemble(rows: _Rows, tables: list[dict], name: str, prov: Provenance):
    order: dict = {}
    for v, vec in enumerate(rows.vecs):
        order.setdefault(vec["subcase"], []).append(v)
    out = []
    for subcase, members in order.items():
        ref, ref_sel = rows.vector(members[0])
        all_sel = bool(ref_sel.all())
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
            if rows.same_rows(v, members[0]):
                shapes[:, j] = rows.values(rows.span(v))[ref_sel]
                continue
            vec, _ = rows.vector(v)
            if rkey is None:
                rkey = ref.dofs[:, 0] * 8 + ref.dofs[:, 1]
            key = vec.dofs[:, 0] * 8 + vec.dofs[:, 1]
            if key.size == rkey.size and np.array_equal(key, rkey):
                shapes[:, j] = vec.values
                continue
            if key.size != rkey.size or np.setxor1d(key, rkey).size:
                diff, hint = _point_diff(ref, vec)
                raise PointSetError(
                    f"{_which(vec)}: points differ from mode {ref.mode} (line {ref.line}): "
                    f"{diff}; expected the same points, of the same types, in every mode of a "
                    f"subcase ({hint})",
                    path=name,
                    line=vec.line,
                )
            srt = np.argsort(key)  # same points in another order: follow the first mode's
            shapes[:, j] = vec.values[srt[np.searchsorted(key, rkey, sorter=srt)]]
        _fill(shapes, rows, fast)
        dofs = ref.dofs
        _, first = np.unique(dofs[:, 0], return_index=True)
        first = np.sort(first)
        vecs = [rows.vecs[v] for v in members]
        mode_ids = np.array([v["mode"] for v in vecs], dtype=np.int64)
        eigs = np.array([np.nan if v["eigenvalue"] is None else v["eigenvalue"] for v in vecs])
        table = _match_table(tables, subcase, mode_ids, eigs, ref.pos)
        gm = gk = None
        if table is not None:
            trows = {r[0]: r for r in table["rows"]}
            gm = np.array([trows[m][5] for m in mode_ids.tolist()])
            gk = np.array([trows[m][6] for m in mode_ids.tolist()])
            eigs = np.where(np.isnan(eigs), [trows[m][2] for m in mode_ids.tolist()], eigs)
        if np.isnan(eigs).any():
            vec = vecs[int(np.argmax(np.isnan(eigs)))]
            raise ReadError(
                f"{_which(vec)}: no 'EIGENVALUE =' above the header and no eigenvalue table "
                "lists this mode; expected one of them",
                path=name,
                line=vec["line"],
            )
        out.append(
            ModeSet(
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
        )
    return out


def _which(vec) -> str:
    """'subcase S, eigenvector M' of a vector record or dict."""
    get = vec.get if isinstance(vec, dict) else (lambda k: getattr(vec, k))
    sc = "" if get("subcase") is None else f"subcase {get('subcase')}, "
    return f"{sc}eigenvector {get('mode')}"


def _point_list(pts: np.ndarray) -> str:
    shown = ", ".join(str(p) for p in pts[:8].tolist())
    more = f" and {pts.size - 8} more" if pts.size > 8 else ""
    return f"{pts.size} point(s) [{shown}{more}]" if pts.size else "no points"


def _normalization(gm, shapes) -> str:
    """'mass' when every generalized mass prints as 1; 'max' when they differ from 1, or,
    without a table, when every vector's largest magnitude prints as 1 (NORM=MAX)."""
    if gm is not None:
        return "mass" if np.all(np.abs(gm - 1.0) <= 1e-4) else "max"
    if shapes.size and np.all(np.abs(np.abs(shapes).max(axis=0) - 1.0) <= 1e-6):
        return "max"
    return "unknown"
