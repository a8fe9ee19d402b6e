"""The lsqi-prep mode-set CSV format (described in ``schemas/modeset-csv.md``).

One row per point per mode, header-driven::

    subcase,mode,eigenvalue,generalized_mass,point,type,t1,t2,t3,r1,r2,r3

On input ``frequency_hz`` may stand for ``eigenvalue``; ``subcase``, ``type``,
``generalized_mass`` and ``r1..r3`` are optional; lines starting with ``#`` are comments,
except ``# normalization: <mass|max|unknown>`` which records the normalization state and
``# rows: <n>``, the number of data rows, which the writer emits so that a file cut short (at a
row boundary, where nothing else shows it) is refused.  A blank component means the DOF is
absent; it must be blank in every mode of the subcase.  Values are written with the shortest
repr that round-trips, so reading what was written is exact.  The text is UTF-8.
"""

from __future__ import annotations

import csv as _csv
import io
import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import ReadError, shown
from ..modeset import COMPONENTS, NORMALIZATIONS, ModeSet, Provenance, file_sha256
from . import register

REQUIRED = ("mode", "point")
KNOWN = (
    "subcase",
    "mode",
    "eigenvalue",
    "frequency_hz",
    "generalized_mass",
    "point",
    "type",
    *COMPONENTS,
)


_INT = re.compile(r"[+-]?[0-9]{1,18}")  # within int64
# Bytes that are not UTF-8 come through the decoder as these (errors="surrogateescape").
_ESCAPED = re.compile("[\udc80-\udcff]")


def _open(source):
    if isinstance(source, io.TextIOBase):
        return source, getattr(source, "name", "<stream>"), "", False
    path = str(source)
    f = open(path, newline="", encoding="utf-8", errors="surrogateescape")
    return f, path, file_sha256(path), True


def _rows(f, name):
    """``(meta, rows, cut)``: ``rows`` the ``(line number, fields)`` of the non-comment,
    non-blank lines (a quoted field may hold a line break, so a row may span lines), ``meta``
    the ``# key: value`` comments as ``{key: (value, line number)}``, ``cut`` the last line's
    number when it has no line break (else None)."""
    meta = {}
    lines = []
    line, lineno = "\n", 0
    for lineno, line in enumerate(f, start=1):
        if not line.isascii():
            bad = _ESCAPED.search(line)
            if bad is not None:
                raise ReadError(
                    f"column {bad.start() + 1}: byte 0x{ord(bad.group()) - 0xDC00:02x} is not "
                    "UTF-8 text (expected a UTF-8 or ASCII file)",
                    path=name,
                    line=lineno,
                )
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s[1:].strip()
            if ":" in body:
                key, _, val = body.partition(":")
                meta[key.strip().lower()] = (val.strip(), lineno)
            continue
        lines.append((lineno, line))
    parsed = _csv.reader(ln for _, ln in lines)
    rows, used = [], 0
    while True:
        try:
            row = next(parsed)
        except StopIteration:
            break
        except _csv.Error as e:
            at = lines[min(max(parsed.line_num, 1), len(lines)) - 1][0]
            what = str(e)
            if "field limit" in what:
                what = (
                    f"a field holds more than {_csv.field_size_limit()} characters (expected "
                    "numbers, ids and a point type)"
                )
            raise ReadError(f"not CSV text: {what}", path=name, line=at) from None
        rows.append((lines[used][0], row))
        used = parsed.line_num
    cut = None if line.endswith(("\n", "\r")) else lineno
    return meta, rows, cut


def _float(text, name, lineno, field):
    try:
        return float(text)
    except ValueError:
        raise ReadError(
            f"field {field!r}: expected a number, found {shown(text)}", path=name, line=lineno
        ) from None


def _int(text, name, lineno, field):
    if _INT.fullmatch(text):
        return int(text)
    raise ReadError(
        f"field {field!r}: expected an integer, found {shown(text)}", path=name, line=lineno
    )


def read(source, *, points=None) -> list[ModeSet]:
    """Read every subcase of a mode-set CSV file (path or text buffer)."""
    f, name, sha, close = _open(source)
    try:
        meta, rows, cut = _rows(f, name)
    finally:
        if close:
            f.close()
    if not rows:
        raise ReadError("no header line found (expected 'mode,point,...')", path=name)
    hline, header = rows[0]
    header = [h.strip().lower() for h in header]
    unknown = [h for h in header if h not in KNOWN]
    if unknown:
        raise ReadError(
            f"header: unknown column(s) {', '.join(shown(h, 40) for h in unknown[:8])}; "
            f"expected columns from {list(KNOWN)}",
            path=name,
            line=hline,
        )
    dup = {h for h in header if header.count(h) > 1}
    if dup:
        raise ReadError(f"header: duplicate column(s) {sorted(dup)}", path=name, line=hline)
    missing = [h for h in REQUIRED if h not in header]
    if "eigenvalue" not in header and "frequency_hz" not in header:
        missing.append("eigenvalue (or frequency_hz)")
    if "t1" not in header:
        missing.append("t1")
    if missing:
        raise ReadError(f"header: missing required column(s) {missing}", path=name, line=hline)
    if "eigenvalue" in header and "frequency_hz" in header:
        raise ReadError(
            "header: give either 'eigenvalue' or 'frequency_hz', not both", path=name, line=hline
        )
    norm, nline = meta.get("normalization", ("unknown", None))
    if norm not in NORMALIZATIONS:
        raise ReadError(
            f"'# normalization:' expected one of {NORMALIZATIONS}, found {shown(norm)}",
            path=name,
            line=nline,
        )
    col = {h: i for i, h in enumerate(header)}
    comps = [c for c in COMPONENTS if c in col]
    keep = None if points is None else {int(p) for p in points}

    # subcase -> mode -> dict
    groups: dict = {}
    for lineno, row in rows[1:]:
        if len(row) != len(header):
            raise ReadError(
                f"expected {len(header)} fields (as in the header), found {len(row)}",
                path=name,
                line=lineno,
            )

        def get(key, row=row):
            return row[col[key]].strip() if key in col else ""

        sc_text = get("subcase")
        subcase = _int(sc_text, name, lineno, "subcase") if sc_text else None
        mode = _int(get("mode"), name, lineno, "mode")
        pid = _int(get("point"), name, lineno, "point")
        ptype = (get("type") or "G").upper()
        if ptype not in ("G", "S", "E"):
            raise ReadError(
                f"field 'type': expected G, S or E, found {shown(ptype)}", path=name, line=lineno
            )
        if "eigenvalue" in col:
            eig = _float(get("eigenvalue"), name, lineno, "eigenvalue")
        else:
            fhz = _float(get("frequency_hz"), name, lineno, "frequency_hz")
            eig = (2.0 * np.pi * fhz) ** 2
        gm_text = get("generalized_mass")
        gm = _float(gm_text, name, lineno, "generalized_mass") if gm_text else np.nan
        vals = []
        for c in comps:
            t = get(c)
            vals.append(_float(t, name, lineno, c) if t else None)
        if ptype != "G" and any(v is not None for v in vals[1:]):
            raise ReadError(
                f"point {pid} is of type {ptype}: expected only t1, found other components",
                path=name,
                line=lineno,
            )
        if vals[0] is None and ptype != "G":
            raise ReadError(f"point {pid}: t1 is blank", path=name, line=lineno)
        modes = groups.setdefault(subcase, {})
        m = modes.get(mode)
        if m is None:
            m = modes[mode] = {"eig": eig, "gm": gm, "line": lineno, "points": {}}
        else:
            if eig != m["eig"]:
                raise ReadError(
                    f"mode {mode}: eigenvalue {eig!r} differs from {m['eig']!r} on line "
                    f"{m['line']}",
                    path=name,
                    line=lineno,
                )
            if not (gm == m["gm"] or (np.isnan(gm) and np.isnan(m["gm"]))):
                raise ReadError(
                    f"mode {mode}: generalized_mass {gm!r} differs from {m['gm']!r} on line "
                    f"{m['line']}",
                    path=name,
                    line=lineno,
                )
        if pid in m["points"]:
            raise ReadError(
                f"subcase {subcase}, mode {mode}: point {pid} given twice (first on line "
                f"{m['points'][pid][2]})",
                path=name,
                line=lineno,
            )
        if keep is None or pid in keep:
            m["points"][pid] = (ptype, vals, lineno)
    if not groups:
        raise ReadError("no data rows after the header", path=name, line=hline)
    prov = Provenance(name, sha, "csv")
    sets = [_assemble(modes, sc, comps, norm, prov, name) for sc, modes in groups.items()]
    # Last, so that a damaged row is named by what is wrong with it where that shows.
    _check_row_count(meta, rows, cut, name, hline)
    return sets


def _check_row_count(meta, rows, cut, name, hline) -> None:
    """A '# rows: n' file (the writer's) must hold n data rows and end with a line break."""
    if "rows" not in meta:
        return
    count, cline = meta["rows"]
    if not _INT.fullmatch(count):
        raise ReadError(
            f"'# rows:' expected the number of data rows, found {shown(count)}",
            path=name,
            line=cline,
        )
    if cut is not None:  # the writer ends every line
        raise ReadError(
            "the file ends in this line, without a line break: expected every line to end "
            "with one, as the writer of '# rows:' files does (the file was cut short?)",
            path=name,
            line=cut,
        )
    if int(count) != len(rows) - 1:
        raise ReadError(
            f"expected {int(count)} data rows (as '# rows:' on line {cline} says), found "
            f"{len(rows) - 1}: rows were lost or added (a cut or edited file?); correct or "
            "remove the '# rows:' line if the file was edited on purpose",
            path=name,
            line=rows[-1][0] if len(rows) > 1 else hline,
        )


def _assemble(modes, subcase, comps, norm, prov, name) -> ModeSet:
    mode_ids = list(modes)
    first = modes[mode_ids[0]]
    # DOF layout from the first mode; every other mode must match it exactly.
    dofs, types = [], {}
    for pid, (ptype, vals, _) in first["points"].items():
        types[pid] = ptype
        if ptype != "G":
            dofs.append((pid, 0))
        else:
            dofs.extend(
                (pid, COMPONENTS.index(c) + 1)
                for c, v in zip(comps, vals, strict=True)
                if v is not None
            )
    shapes = np.empty((len(dofs), len(mode_ids)))
    for j, mid in enumerate(mode_ids):
        pts = modes[mid]["points"]
        if pts.keys() != first["points"].keys():
            lost = sorted(set(first["points"]) - set(pts))
            extra = sorted(set(pts) - set(first["points"]))
            raise ReadError(
                f"subcase {subcase}, mode {mid}: points differ from mode {mode_ids[0]} "
                f"(missing {lost[:8]}, extra {extra[:8]})",
                path=name,
                line=modes[mid]["line"],
            )
        col = []
        for pid, (ptype, vals, lineno) in pts.items():
            if ptype != types[pid]:
                raise ReadError(
                    f"point {pid}: type {ptype} here but {types[pid]} in mode {mode_ids[0]}",
                    path=name,
                    line=lineno,
                )
            if ptype != "G":
                col.append(vals[0])
                continue
            present = [v is not None for v in vals]
            ref = [v is not None for v in first["points"][pid][1]]
            if present != ref:
                raise ReadError(
                    f"point {pid}, mode {mid}: blank components differ from mode {mode_ids[0]}",
                    path=name,
                    line=lineno,
                )
            col.extend(v for v in vals if v is not None)
        shapes[:, j] = col
    dofs_a = np.array(dofs, dtype=np.int64).reshape(-1, 2)
    pids = np.array(list(types), dtype=np.int64)
    ptypes = np.array([types[p] for p in pids], dtype="<U1")
    gm = np.array([modes[m]["gm"] for m in mode_ids])
    return ModeSet(
        point_ids=pids,
        point_types=ptypes,
        dofs=dofs_a,
        shapes=shapes,
        mode_ids=np.array(mode_ids),
        eigenvalues=np.array([modes[m]["eig"] for m in mode_ids]),
        generalized_mass=None if np.all(np.isnan(gm)) else gm,
        subcase=subcase,
        normalization=norm,
        provenance=prov,
    )


def _fmt(v: float) -> str:
    return repr(float(v))


def write(modesets: ModeSet | Iterable[ModeSet], target) -> None:
    """Write mode sets as CSV to a path or text buffer, values exactly as held."""
    if isinstance(modesets, ModeSet):
        modesets = [modesets]
    modesets = list(modesets)
    has_r = any(np.any(ms.dofs[:, 1] >= 4) for ms in modesets)
    comps = COMPONENTS if has_r else COMPONENTS[:3]
    header = ["subcase", "mode", "eigenvalue", "generalized_mass", "point", "type", *comps]
    norms = {ms.normalization for ms in modesets}
    close = False
    if isinstance(target, (str, Path)):
        f = open(target, "w", newline="", encoding="utf-8")
        close = True
    else:
        f = target
    try:
        f.write("# lsqi-prep mode set\n")
        if len(norms) == 1:
            f.write(f"# normalization: {norms.pop()}\n")
        f.write(f"# rows: {sum(ms.point_ids.size * ms.n_modes for ms in modesets)}\n")
        f.write(",".join(header) + "\n")
        for ms in modesets:
            sc = "" if ms.subcase is None else str(ms.subcase)
            # Per point: the row slots its DOFs go to.
            pts = ms.point_ids
            ptype = dict(zip(pts.tolist(), ms.point_types.tolist(), strict=True))
            order = {int(p): i for i, p in enumerate(pts)}
            slot = np.where(ms.dofs[:, 1] == 0, 0, ms.dofs[:, 1] - 1)
            rowi = np.array([order[int(p)] for p in ms.dofs[:, 0]], dtype=np.int64)
            for j in range(ms.n_modes):
                table = np.full((len(pts), len(comps)), "", dtype=object)
                table[rowi, slot] = [_fmt(v) for v in ms.shapes[:, j]]
                gm = "" if ms.generalized_mass is None else _fmt(ms.generalized_mass[j])
                lead = f"{sc},{ms.mode_ids[j]},{_fmt(ms.eigenvalues[j])},{gm},"
                for i, p in enumerate(pts.tolist()):
                    f.write(f"{lead}{p},{ptype[p]},{','.join(table[i])}\n")
    finally:
        if close:
            f.close()


def _sniff(head: str) -> bool:
    for line in head.splitlines():
        s = line.strip().lower()
        if not s or s.startswith("#"):
            continue
        return "mode" in s.split(",") and "point" in s.split(",")
    return False


register("csv", ("csv",), read, sniff=_sniff, description="lsqi-prep mode-set CSV")
