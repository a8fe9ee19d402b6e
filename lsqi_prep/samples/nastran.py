"""Writers of Nastran-style text files (f06, punch, bulk data) from mode sets.

The layout copies what MSC Nastran prints for SOL 103 (column positions, header lines, page
breaks); the files say in their header that they were written by lsqi-prep, not by Nastran.
They exist to give the readers realistic input and to let a benchmark generate large files.

* f06: a case-control echo page, the ``R E A L   E I G E N V A L U E S`` table, then one
  ``R E A L   E I G E N V E C T O R   N O .`` table per mode, 50 points a page, the page header
  and the eigenvalue/cycles lines repeated on each continuation page.  Values in 13.6E, exact
  zeros printed ``0.0`` as Nastran does.
* punch: ``$TITLE`` .. ``$EIGENVALUE`` blocks per mode, ``G`` lines with T1-T3 and ``-CONT-``
  lines with R1-R3 (E18.6 fields), a card counter in columns 73-80.  LF line ends.  The vectors
  are the ones the f06 prints (same NORM); a punch file carries no generalized masses.
* bulk data: ``GRID`` cards, small-field or large-field (``GRID*`` with a ``*`` continuation
  line), in the basic frame (CP and CD blank or 0) or in a rectangular frame written as a
  ``CORD2R`` card (CP and CD that frame; :func:`to_output_frames` expresses a mode set's
  components in those frames, as Nastran prints them).
"""

from __future__ import annotations

import datetime
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from ..modeset import ModeSet

#: Points printed per eigenvector page, as MSC Nastran does.
POINTS_PER_PAGE = 50
#: Eigenvalue-table rows per page.
ROWS_PER_PAGE = 50
#: The run date printed in page headers (fixed, so output is reproducible).
DEFAULT_DATE = datetime.date(2024, 1, 1)
#: Printed where Nastran prints its version (20 columns).
PROGRAM = "LSQI-PREP SAMPLE 1.0"

_EIG_HEAD = (
    "   MODE    EXTRACTION      EIGENVALUE            RADIANS             CYCLES"
    "            GENERALIZED         GENERALIZED",
    "    NO.       ORDER                                                        "
    "               MASS              STIFFNESS",
)
_VEC_HEAD = (
    "      POINT ID.   TYPE          T1             T2             T3             R1"
    "             R2             R3"
)


def _e13(v: float) -> str:
    """13.6E as Nastran prints it in f06 tables; an exact zero prints as ``0.0``."""
    if v == 0.0 or abs(v) < 1e-99:
        return " 0.0         "
    return f"{v:13.6E}"


def _header(title: str, subtitle: str, label: str, page: int, date: datetime.date) -> list[str]:
    month = date.strftime("%B").upper()
    when = f"{month:>9s} {date.day:3d}, {date.year:4d}"
    line1 = f"1    {title[:69]:<69s}{when}  {PROGRAM[:20]:<20s}   PAGE{page:6d}"
    line2 = f"     {subtitle[:127]:<127s}"
    return [line1, line2, ("0" + label)[:132].ljust(132)]


def _modes_for(modeset: ModeSet, norm: str) -> tuple[np.ndarray, np.ndarray]:
    """Vectors and generalized masses as printed under NORM=MAX or NORM=MASS."""
    if norm not in ("max", "mass"):
        raise ValueError(f"norm: expected 'max' or 'mass', found {norm!r}")
    ms = modeset.mass_normalized()
    shapes = ms.shapes
    if norm == "mass":
        return shapes, np.ones(ms.n_modes)
    k = np.argmax(np.abs(shapes), axis=0)
    peak = shapes[k, np.arange(ms.n_modes)]
    if np.any(peak == 0):
        raise ValueError(f"{modeset.describe()}: a mode is identically zero; cannot scale to MAX")
    return shapes / peak, 1.0 / peak**2


def _point_rows(modeset: ModeSet) -> list[tuple[int, str, np.ndarray]]:
    """Per point: (id, type, row index per component 1..6 or -1)."""
    index = {}
    for r, (p, c) in enumerate(modeset.dofs.tolist()):
        index.setdefault(p, [-1] * 6)[max(c, 1) - 1] = r
    return [
        (int(p), str(t), np.array(index[int(p)]))
        for p, t in zip(modeset.point_ids, modeset.point_types, strict=True)
    ]


def write_f06(
    modeset: ModeSet,
    path: str | Path,
    *,
    norm: str = "max",
    title: str = "LSQI-PREP SAMPLE MODEL",
    subtitle: str = "",
    label: str = "",
    date: datetime.date = DEFAULT_DATE,
) -> None:
    """Write a SOL 103 style f06 of one mode set.

    Parameters
    ----------
    modeset : ModeSet
        Mass-normalized, or with generalized masses so it can be (``mass_normalized()``).
    path : str or Path
    norm : {"max", "mass"}
        ``"max"``: each vector scaled so its largest-magnitude component is +1 and the
        generalized masses printed accordingly (Nastran NORM=MAX); ``"mass"``: unit
        generalized masses.
    title, subtitle, label : str
        Case-control TITLE, SUBTITLE and LABEL, printed on every page header.
    date : datetime.date
        Printed in the page headers.
    """
    shapes, gm = _modes_for(modeset, norm)
    lam = modeset.eigenvalues
    rad = np.sqrt(np.abs(lam))
    cyc = rad / (2.0 * np.pi)
    sc = 1 if modeset.subcase is None else modeset.subcase
    sc_label = f"{'':108s}SUBCASE {sc}"
    title, subtitle = title.upper(), subtitle.upper()
    out: list[str] = []
    page = 0

    def new_page(lab: str):
        nonlocal page
        page += 1
        out.extend(_header(title, subtitle, lab, page, date))

    new_page("")
    out.append("0" + "C A S E    C O N T R O L    E C H O".rjust(76))
    out.append("                 COMMAND")
    out.append("                 COUNT")
    deck = [
        f"TITLE = {title}",
        f"SUBTITLE = {subtitle}",
        f"LABEL = {label}",
        "ECHO = NONE",
        f"SUBCASE {sc}",
        "   METHOD = 1",
        "   DISPLACEMENT(PRINT,PUNCH) = ALL",
        "BEGIN BULK",
    ]
    for i, card in enumerate(deck, 1):
        out.append(f"{i:19d}      {card}")
    out.append("0" + " " * 40 + "SYNTHETIC OUTPUT WRITTEN BY LSQI-PREP (NOT A NASTRAN RUN)")
    out.append(" " + f"EIGENVECTOR NORMALIZATION = {norm.upper()}")

    for start in range(0, modeset.n_modes, ROWS_PER_PAGE):
        new_page(sc_label)
        out.append(" ")
        out.append(" " * 46 + "R E A L   E I G E N V A L U E S")
        out.extend(_EIG_HEAD)
        for j in range(start, min(start + ROWS_PER_PAGE, modeset.n_modes)):
            out.append(
                f"{modeset.mode_ids[j]:9d}{j + 1:10d}{lam[j]:20.6E}{rad[j]:20.6E}"
                f"{cyc[j]:20.6E}{gm[j]:20.6E}{lam[j] * gm[j]:20.6E}"
            )
    points = _point_rows(modeset)
    for j in range(modeset.n_modes):
        col = np.append(shapes[:, j], 0.0)  # index -1 -> 0.0 for absent components
        for start in range(0, len(points), POINTS_PER_PAGE):
            new_page(sc_label)
            out.append(f"      EIGENVALUE = {_e13(lam[j])}")
            out.append(
                f"          CYCLES = {_e13(cyc[j])}         "
                f"R E A L   E I G E N V E C T O R   N O .{modeset.mode_ids[j]:11d}"
            )
            out.append(" ")
            out.append(_VEC_HEAD)
            for pid, ptype, rows in points[start : start + POINTS_PER_PAGE]:
                vals = col[rows] if ptype == "G" else col[rows[:1]]
                text = "".join("  " + _e13(v) for v in vals)
                out.append(f"{pid:14d}      {ptype}   {text}".rstrip())
    new_page(sc_label)
    out.append("1" + " " * 40 + "* * * END OF JOB * * *")
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(out) + "\n")


def write_punch(
    modeset: ModeSet,
    path: str | Path,
    *,
    norm: str = "max",
    title: str = "LSQI-PREP SAMPLE MODEL",
    subtitle: str = "",
    label: str = "",
) -> None:
    """Write the eigenvectors of one mode set as a Nastran punch file.

    Parameters
    ----------
    modeset : ModeSet
        Mass-normalized, or with generalized masses so it can be.
    path : str or Path
    norm : {"max", "mass"}
        As for :func:`write_f06`: the punch holds the vectors the f06 of the same run prints
        (``"max"``: largest-magnitude component +1).  The generalized masses are not in a
        punch file; a reader needs the f06 (or a statement) to mass-normalize.
    title, subtitle, label : str
        Written on the ``$TITLE``, ``$SUBTITLE`` and ``$LABEL`` lines of every mode block.
    """
    shapes, _ = _modes_for(modeset, norm)
    ms = modeset
    sc = 1 if ms.subcase is None else ms.subcase
    points = _point_rows(ms)
    out: list[str] = []

    def card(text: str):
        out.append(f"{text[:72]:<72s}{len(out) + 1:8d}")

    for j in range(ms.n_modes):
        card(f"$TITLE   = {title.upper()}")
        card(f"$SUBTITLE= {subtitle.upper()}")
        card(f"$LABEL   = {label.upper()}")
        card("$EIGENVECTOR")
        card("$REAL OUTPUT")
        card(f"$SUBCASE ID = {sc:11d}")
        card(f"$EIGENVALUE = {ms.eigenvalues[j]:14.7E}  MODE = {ms.mode_ids[j]:5d}")
        col = np.append(shapes[:, j], 0.0)
        for pid, ptype, rows in points:
            vals = col[rows]
            if ptype != "G":
                card(f"{pid:10d}       {ptype}{vals[0]:18.6E}")
                continue
            card(f"{pid:10d}       G" + "".join(f"{v:18.6E}" for v in vals[:3]))
            card("-CONT-            " + "".join(f"{v:18.6E}" for v in vals[3:]))
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(out) + "\n")


def _real(x: float, width: int) -> str:
    """A Nastran real in at most ``width`` characters (always with a decimal point)."""
    x = float(x)
    if x == 0.0:
        return "0."
    for digits in range(17, 0, -1):
        s = f"{x:.{digits}g}"
        if "e" in s:
            mant, exp = s.split("e")
            s = f"{mant if '.' in mant else mant + '.'}E{int(exp)}"
        elif "." not in s:
            s += "."
        if len(s) <= width:
            return s
    raise ValueError(f"cannot write {x!r} in {width} characters")


def _fields8(name: str, *values: str) -> str:
    """A small-field card: the name (or a blank continuation) left-aligned in field 1, the
    values right-aligned in 8-column fields."""
    return (f"{name:<8s}" + "".join(f"{v:>8s}" for v in values)).rstrip()


def write_bdf(
    points_xyz: Mapping[int, Iterable[float]],
    path: str | Path,
    *,
    large_field: Iterable[int] = (),
    comments: Iterable[str] = (),
    frames: Mapping[int, object] | None = None,
    grid_frames: Mapping[int, int] | None = None,
) -> None:
    """Write GRID cards (and CORD2R cards) as a bulk-data file.

    Parameters
    ----------
    points_xyz : mapping of int to (3,) float
        Grid id -> basic coordinates, m; written in the mapping's order.
    path : str or Path
    large_field : iterable of int
        Grids written as large-field ``GRID*`` cards (16-column fields, ``*`` continuation);
        the others are small-field (8-column) cards.
    comments : iterable of str
        Lines written as ``$`` comments at the top.
    frames : mapping of int to lsqi_prep.geometry.Frame, optional
        Rectangular frames defined in the basic frame, written as CORD2R cards (A the origin,
        B on the z axis, C in the x-z plane).
    grid_frames : mapping of int to int, optional
        Grid id -> frame id: the grid's position is written in that frame (CP) and its
        displacements are output in it (CD).
    """
    large = {int(g) for g in large_field}
    frames = dict(frames or {})
    grid_frames = {int(g): int(c) for g, c in (grid_frames or {}).items()}
    out = [f"$ {c}".rstrip() for c in comments]
    out.append("BEGIN BULK")
    for cid, fr in frames.items():
        if fr.kind != "R":
            raise ValueError(f"frame {cid}: only rectangular frames are written, not {fr.kind!r}")
        a = fr.origin
        b = a + fr.rotation[:, 2]
        c = a + fr.rotation[:, 0]
        out.append(_fields8("CORD2R", str(int(cid)), "0", *(_real(v, 8) for v in (*a, *b))))
        out.append(_fields8("", *(_real(v, 8) for v in c)))
    for gid, xyz in points_xyz.items():
        gid = int(gid)
        cid = grid_frames.get(gid, 0)
        p = np.asarray([float(v) for v in xyz])
        if cid:
            fr = frames[cid]
            p = fr.rotation.T @ (p - fr.origin)
        x, y, z = (float(v) for v in p)
        if gid in large:
            out.append(f"GRID*   {gid:>16d}{cid:>16d}{_real(x, 16):>16s}{_real(y, 16):>16s}")
            out.append(f"*       {_real(z, 16):>16s}{cid:>16d}")
        elif cid:
            out.append(
                _fields8(
                    "GRID", str(gid), str(cid), _real(x, 8), _real(y, 8), _real(z, 8), str(cid)
                )
            )
        else:
            out.append(
                f"GRID    {gid:>8d}{'':8s}{_real(x, 8):>8s}{_real(y, 8):>8s}"
                f"{_real(z, 8):>8s}".rstrip()
            )
    out.append("ENDDATA")
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(out) + "\n")


def to_output_frames(modeset: ModeSet, frames: Mapping[int, object], grid_frames) -> ModeSet:
    """The mode set with each grid's components in its output frame (the inverse of
    :func:`lsqi_prep.geometry.to_basic` for rectangular frames): ``v_local = R^T v_basic`` for
    the translations and the rotations of every grid in ``grid_frames``."""
    shapes = modeset.shapes.copy()
    row = {(int(p), int(c)): i for i, (p, c) in enumerate(modeset.dofs.tolist())}
    for gid, cid in grid_frames.items():
        rot = frames[int(cid)].rotation
        for first in (1, 4):
            rows = [row.get((int(gid), c)) for c in range(first, first + 3)]
            if None in rows:
                continue
            shapes[rows] = rot.T @ modeset.shapes[rows]
    return modeset.replace(shapes=shapes)
