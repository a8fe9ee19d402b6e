"""Nastran punch files (``.pch``): real eigenvectors in SORT1 layout.

A punch file is a sequence of blocks, each a run of ``$`` header lines followed by data lines,
all 80 columns wide with a card counter in columns 73-80::

    $TITLE   = MSC/MD NASTRAN MODES ANALYSIS SET                                   1
    $SUBTITLE=                                                                     2
    $LABEL   =                                                                     3
    $EIGENVECTOR                                                                   4
    $REAL OUTPUT                                                                   5
    $SUBCASE ID =           1                                                      6
    $EIGENVALUE =  1.9994435E+02  MODE =     1                                     7
             1       G      0.000000E+00     -7.205104E-02      0.000000E+00       8
    -CONT-                  0.000000E+00      0.000000E+00     -1.670203E-02       9

A grid point line is ``(I10, 7X, A1, 3E18.6, I8)``: point id in columns 1-10, point type in
column 18, T1 T2 T3 in columns 19-36, 37-54 and 55-72; the ``-CONT-`` line after it holds R1 R2
R3 in the same columns.  A scalar or extra point (type ``S`` or ``E``) has one value, in T1.

Blocks of type ``$EIGENVECTOR`` (or ``$DISPLACEMENTS`` with an ``$EIGENVALUE =`` line) and
``$REAL OUTPUT`` are read, one mode per block; blocks of other output (forces, stresses,
``(SOLUTION SET)`` histories, ...) are passed over.  Complex output (``$REAL-IMAGINARY`` or
``$MAGNITUDE-PHASE``) and SORT2 output (``$POINT ID =``) of eigenvectors are refused.

A punch file prints no generalized masses, so the mode sets come back with
``generalized_mass=None`` and ``normalization="unknown"``; the eigenvalue is the one on the
``$EIGENVALUE =`` header.

A damaged file is refused, naming the line.  When line 1 has a card counter, every line must
have one, each one more than the line before (restarting at 1 only on a ``$TITLE`` line):
a lost, repeated or reordered line is a jump.  With or without one, a header that names no
output (its ``$EIGENVECTOR`` line lost), a mode header without the ``$SUBCASE ID`` line the
others have, a field the line ends inside, text past column 80 and a file that ends inside a
line are refused; a mode with points the first mode of its subcase does not have (or the
reverse) already was.  A file cut exactly at a block boundary looks complete: the companion
eigenvalue table, which lists every computed vector, shows what is missing (see
:func:`lsqi_prep.prepare.attach_companion`).

A file is memory-mapped (its SHA-256 computed on a second thread meanwhile) and read in pieces of
a few megabytes that end before a point line; each piece is seen as a character matrix (a view
of the map when its lines are all of one length, as Nastran writes them) and its header lines
are interpreted one by one (there are a handful per mode), while its data lines are checked and
converted all at once with numpy: each field's text is gathered as three 8-byte words and
converted by integer arithmetic (:func:`._fortran.parse_e18_words`), the few fields in another
form by the general parser.  The mode shapes are written into the matrix a band of points at a
time.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ..errors import ReadError, listed, shown
from ..modeset import ModeSet, Provenance
from . import point_filter, register
from ._fortran import FortranFloatError, parse_char_matrix, parse_e18_words, parse_float
from ._input import MappedInput

#: Columns that hold data; 73-80 are the card counter.
_DATA_COLS = 72
_COUNTER_END = 80
#: One more in column 80: the top byte of a counter's little-endian word.  Adding one to a
#: counter ending in k nines (k = 1..7) adds one to the column before them (or makes it a "1"
#: where it was blank) and takes 9 from each of them: those words are the carries.
_COUNTER_STEP = np.uint64(1 << 56)


def _carries() -> np.ndarray:
    out = []
    for k in range(1, 8):
        nines = sum(9 << (8 * j) for j in range(8 - k, 8))
        for up in (1, ord("1") - ord(" ")):
            out.append(((up << (8 * (7 - k))) - nines) % (1 << 64))
    return np.array(out, dtype=np.uint64)


_COUNTER_CARRIES = _carries()
_COUNTER_STEPS = {int(_COUNTER_STEP), *_COUNTER_CARRIES.tolist()}
_POW8 = 10 ** np.arange(7, -1, -1, dtype=np.int64)
#: Value fields (0-based half-open column ranges) and their names on the two lines of a grid.
_FIELD_START = 18
_FIELD_W = 18
_NAMES = (("T1", "T2", "T3"), ("R1", "R2", "R3"))
#: Bytes read at a time: large enough to amortize numpy calls, small enough to stay in cache.
_CHUNK_BYTES = 1 << 23
#: Bytes of each row of a piece's matrix that can be read: the last field's words end there.
_WORDS_END = _FIELD_START + 2 * _FIELD_W + 21
#: Values per band of the mode-shape matrix written at a time (1 MB: stays in cache).
_BAND_VALUES = 1 << 17
#: Rows per batch when building the character matrix of lines of uneven length.
_BATCH = 1 << 15

_K_HEADER, _K_POINT, _K_CONT, _K_BLANK = 0, 1, 2, 3
_SP, _DOLLAR, _DASH, _LF, _CR = (ord(c) for c in " $-\n\r")
_CONT_WORD = np.uint64(int.from_bytes(b"-CONT-", "little"))
_LOW6 = np.uint64(0xFFFFFFFFFFFF)
_BYTE, _U8 = np.uint64(0xFF), np.uint64(8)
_TYPES = "GSE"
_TYPE_CODE = np.full(256, 255, dtype=np.uint8)
for _i, _c in enumerate(_TYPES):
    _TYPE_CODE[ord(_c)] = _i
# Order-independent fingerprint of a mode's full point list (kept even when points= drops most).
_MIX1 = np.uint64(0x9E3779B97F4A7C15)
_MIX2 = np.uint64(0xBF58476D1CE4E5B9)

_EIG = re.compile(r"\$EIGENVALUE\s*=\s*(\S+)\s+MODE\s*=\s*(\d{1,9})\s*$", re.IGNORECASE)
_SUBCASE = re.compile(r"\$SUBCASE ID\s*=\s*(-?\d{1,9})(?!\d)", re.IGNORECASE)
_DATATYPES = (
    "EIGENVECTOR",
    "DISPLACEMENT",
    "VELOCITY",
    "ACCELERATION",
    "SPCF",
    "MPCF",
    "OLOADS",
    "ELEMENT FORCES",
    "ELEMENT STRESSES",
    "ELEMENT STRAINS",
    "STRESSES AT GRID POINTS",
    "NON-LINEAR-FORCES",
    "GRID POINT FORCE BALANCE",
    "ELEMENT STRAIN ENERGIES",
)
# What a line naming the output can hold: Nastran writes upper case labels.
_LABEL_TEXT = re.compile(r"[A-Z][A-Z0-9 ()/,.=:'*+-]*")
_COMPLEX = {"REAL-IMAGINARY OUTPUT": "real-imaginary", "MAGNITUDE-PHASE OUTPUT": "magnitude-phase"}


@dataclasses.dataclass
class _Header:
    """What the header lines since the last ``$TITLE`` said."""

    datatype: str | None = None
    output: str | None = None
    output_line: tuple[int, str] | None = None
    subcase: int | None = None
    eig: tuple[int, str] | None = None
    sort2: tuple[int, str] | None = None
    after_label: bool = False


@dataclasses.dataclass
class _Segment:
    """The data lines after one header run."""

    modal: bool
    datatype: str
    line: int
    subcase: int | None = None
    mode: int = 0
    eigenvalue: float = 0.0
    has_data: bool = False
    n_points: int = 0
    fingerprint: int = 0


class _Parser:
    def __init__(self, name: str, keep: np.ndarray | None):
        self.name = name
        self.keep = keep
        self.line0 = 0  # lines before the current piece
        self.hdr = _Header()
        self.segments: list[_Segment] = []
        self.modal = np.zeros(0, dtype=bool)
        self.typeless: dict[int, list[str]] = {}  # segments whose header names no output
        self.cur = -1  # segment the next data line belongs to
        self.acc: list[tuple] = []  # per piece: (segment, point, type code, line, values)
        self.after: str | None = None
        # Card counter (columns 73-80): None until line 1 says whether the file has one, then
        # False (none) or True; ``count`` is (line, value) of the last counted line (value
        # None after an overflowed counter).
        self.counter: bool | None = None
        self.cut: int | None = None  # the line the file ends in, with no line break
        self.count: tuple[int, int | None] | None = None

    def error(self, message: str, line: int | None = None) -> ReadError:
        return ReadError(message, path=self.name, line=line)

    # ------------------------------------------------------------------ one piece
    def feed(self, b: memoryview, after: str | None) -> None:
        """Parse one piece; ``after`` is the line that follows it (None at end of file)."""
        self.after = after
        if not len(b):
            return
        unterminated = b[-1] != _LF  # only the end of the file can be
        if unterminated:
            b = memoryview(bytes(b) + b"\n")
        arr = np.frombuffer(b, dtype=np.uint8)
        ends = _line_ends(arr)
        n = ends.size
        starts = np.empty(n, dtype=np.int64)
        starts[0] = 0
        starts[1:] = ends[:-1] + 1
        cr = ends > starts
        cr[cr] = arr[ends[cr] - 1] == _CR
        ends = ends - cr
        lengths = ends - starts
        m, flat, stride = _matrix(arr, starts, lengths)

        kind = np.full(n, _K_POINT, dtype=np.int8)
        # Columns 1-16 of every line as two words: one pass over the piece's lines.
        w = np.array(np.ndarray((n, 2), "<u8", buffer=flat, strides=(stride, 8)))
        c0 = (w[:, 0] & _BYTE).astype(np.uint8)
        kind[c0 == _DOLLAR] = _K_HEADER
        kind[(w[:, 0] & _LOW6) == _CONT_WORD] = _K_CONT
        cand = np.flatnonzero((c0 == _SP) & (((w[:, 1] >> _U8) & _BYTE) == _SP))
        kind[cand[np.all(m[cand] == _SP, axis=1)]] = _K_BLANK

        ctx = _Piece(b, starts, ends, lengths, m, kind, self.line0, flat, stride, flat is arr)
        if self.counter is not False:
            self._counters(ctx, arr)
        seg = self._headers(ctx)
        self._data(ctx, seg, unterminated)
        self.line0 += n

    # ------------------------------------------------------------------ card counter
    def _counters(self, p: _Piece, arr: np.ndarray) -> None:
        """Check that the card counter (columns 73-80) goes up by one from line to line.

        Nastran numbers every punched card; a file whose first line has a counter must have
        one on every line (entirely blank lines aside), each one more than the line before, or
        restarting at 1 on a ``$TITLE`` line (punch files written one after the other).  A
        jump means lines were lost (a cut or edited file), which the blocks alone may not
        show.  Most steps change the last column only; the others are converted and checked.
        The line after the piece is checked too, so that a lost line is reported before what
        its loss does to the header above it.
        """
        n = p.kind.size
        if p.uniform and p.lengths[0] >= _COUNTER_END:  # lines of one length: a strided view
            w = np.array(
                np.ndarray((n,), "<u8", buffer=arr, offset=_DATA_COLS, strides=(p.stride,))
            )
            rows = np.arange(n)
        else:
            has = p.lengths >= _COUNTER_END
            blank = ~has & (p.kind == _K_BLANK)
            blank[blank] = [not p.text(int(i)).strip() for i in np.flatnonzero(blank)]
            rows = np.flatnonzero(~blank)  # every line but the entirely blank ones counts
            w = np.zeros(rows.size, dtype=np.uint64)
            ok = has[rows]
            if ok.any():
                slide = np.ndarray((arr.size - 7,), "<u8", buffer=arr, strides=(1,))
                w[ok] = slide[p.starts[rows[ok]] + _DATA_COLS]
        texts = {}  # counted line -> its text, for the few lines looked at
        after = self.after
        if after is not None and after.strip():
            field = after[_DATA_COLS:_COUNTER_END].encode("latin-1", "replace").ljust(8, b"\0")
            w = np.append(w, np.frombuffer(field, "<u8"))
            rows = np.append(rows, n)
            texts[w.size - 1] = after
        if not rows.size:
            return

        def text(k: int) -> str:
            if k not in texts:
                texts[k] = p.text(int(rows[k]))
            return texts[k]

        if self.counter is None:
            value, ok, _ = _counter_values(w[:1])
            self.counter = bool(ok[0]) and rows[0] == 0
            if not self.counter:
                return
            if value[0] != 1 and not _is_title(text(0)):
                raise self.error(
                    f"card counter (columns 73-80) is {value[0]} on the first line, expected 1 "
                    f"(or a '$TITLE' line there): the start of the file is missing?",
                    1,
                )
            self.count = (1, w[0])
        # A step of one changes the counter's text in a way that depends only on how many
        # nines it ends in (the step word): the other steps are converted and checked.
        step = w[1:] - w[:-1]
        odd = np.flatnonzero(step != _COUNTER_STEP)
        odd = odd[~np.isin(step[odd], _COUNTER_CARRIES)] + 1
        if p.line0 + rows[0] and (int(w[0]) - int(self.count[1])) % 2**64 not in _COUNTER_STEPS:
            odd = np.concatenate(([0], odd))  # the piece's first line, after the last one
        if odd.size:
            value, ok, star = _counter_values(w[odd])
            prev = np.where(odd > 0, w[np.maximum(odd - 1, 0)], self.count[1])
            pvalue, pok, pstar = _counter_values(prev)
            bad = ~star & (~ok | ~pstar & pok & (value != pvalue + 1))
            for k in np.flatnonzero(bad).tolist():
                c = int(odd[k])
                if ok[k] and value[k] == 1 and _is_title(text(c)):
                    continue  # a punch file appended to another one
                raise self._counter_error(
                    text(c),
                    p.line0 + int(rows[c]) + 1,
                    int(value[k]) if ok[k] else None,
                    int(pvalue[k]),
                    p.line0 + int(rows[c - 1]) + 1 if c > 0 else self.count[0],
                )
        last = w.size - 1 - (after is not None and after.strip() != "")
        if last >= 0:
            self.count = (p.line0 + int(rows[last]) + 1, w[last])

    def _counter_error(self, text: str, line: int, value, before: int, before_line: int):
        expected = before + 1
        if value is None and len(text) < _COUNTER_END:
            what = (
                f"expected {expected} there (one more than on line {before_line}), found a "
                f"line of only {len(text)} characters (truncated?)"
            )
        elif value is None:
            what = (
                f"expected {expected} (one more than on line {before_line}), found "
                f"{text[_DATA_COLS:_COUNTER_END]!r}"
            )
        elif value > expected:
            what = (
                f"jumps from {before} on line {before_line} to {value}, expected {expected}: "
                f"{value - expected} card(s) missing or out of order (a cut or edited file?)"
            )
        else:
            what = (
                f"goes from {before} on line {before_line} to {value}, expected {expected}: "
                "cards repeated or out of order (an edited file?)"
            )
        return self.error(f"card counter (columns 73-80) {what}", line)

    def _headers(self, p: _Piece) -> np.ndarray:
        """Interpret the header runs of a piece; the segment of every line of it."""
        hdr = np.flatnonzero(p.kind == _K_HEADER)
        n = p.kind.size
        carried = self.cur  # lines before the first run continue the previous piece's segment
        if hdr.size == 0:
            return np.full(n, carried, dtype=np.int64)
        # Header lines with no data line between them form one run (blank lines don't count).
        ndata = np.cumsum((p.kind == _K_POINT) | (p.kind == _K_CONT))
        npoint = np.cumsum(p.kind == _K_POINT)
        brk = np.ones(hdr.size, dtype=bool)
        brk[1:] = ndata[hdr[1:]] != ndata[hdr[:-1]]
        first = np.flatnonzero(brk)
        bounds = np.append(first, hdr.size)
        run_start = hdr[first]
        run_seg = np.empty(first.size, dtype=np.int64)
        prev_end = -1  # last line of the previous run (or before the piece)
        for r in range(first.size):
            idx = hdr[bounds[r] : bounds[r + 1]]
            # Point lines between the previous run and this one belong to the current segment.
            lo = npoint[prev_end] if prev_end >= 0 else 0
            if npoint[idx[0]] - lo > 0 and self.cur >= 0:
                self.segments[self.cur].has_data = True
            self._run([(p.line0 + int(i) + 1, p.text(int(i))) for i in idx])
            run_seg[r] = self.cur
            prev_end = int(idx[-1])
        self.modal = np.array([s.modal for s in self.segments], dtype=bool)
        pos = np.searchsorted(run_start, np.arange(n), side="right") - 1
        return np.where(pos >= 0, run_seg[np.maximum(pos, 0)], carried)

    def _run(self, lines: list[tuple[int, str]]) -> None:
        """Interpret one run of header lines; start a new segment when it says anything."""
        said = False
        for ln, text in lines:
            s = text[:_DATA_COLS].rstrip()
            key = s[1:].lstrip().upper()
            h = self.hdr
            if key.startswith("TITLE"):
                self.hdr = _Header()
                said = True
            elif key.startswith("SUBTITLE"):
                said = True
            elif key.startswith("LABEL"):
                h.after_label = said = True
            elif key.startswith("REAL OUTPUT"):
                h.output, h.output_line, said = "real", (ln, s), True
            elif key in _COMPLEX or key.split(" ", 1)[0] + " OUTPUT" in _COMPLEX:
                h.output, h.output_line, said = "complex", (ln, s), True
            elif key.startswith("SUBCASE ID"):
                mt = _SUBCASE.match(s)
                if mt is None:
                    raise self.error(f"expected '$SUBCASE ID = <integer>', found {shown(s)}", ln)
                h.subcase, said = int(mt.group(1)), True
            elif key.startswith("EIGENVALUE"):
                h.eig, said = (ln, s), True
            elif key.startswith("POINT ID"):
                h.sort2, said = (ln, s), True
            elif key.startswith(("ELEMENT ID", "ELEMENT TYPE", "FREQUENCY", "TIME", "PUNCHED")):
                said = True
            elif h.datatype is None and (h.after_label or key.startswith(_DATATYPES)):
                if not _LABEL_TEXT.fullmatch(s[1:].lstrip()):
                    raise self.error(
                        "expected a line naming the output (such as '$EIGENVECTOR' or "
                        f"'$DISPLACEMENTS') after '$LABEL', found {shown(s)}",
                        ln,
                    )
                h.datatype, said = key, True
        if not said:
            return  # a comment run: the data after it continue the current segment
        self._close(lines[0])
        self.segments.append(self._segment(lines[0][0]))
        self.cur = len(self.segments) - 1
        if self.hdr.datatype is None:
            self.typeless[self.cur] = [text for _, text in lines]

    def _segment(self, line: int) -> _Segment:
        h = self.hdr
        dt = h.datatype or ""
        vector = dt.startswith(("EIGENVECTOR", "DISPLACEMENT")) and "SOLUTION SET" not in dt
        eigvec = vector and dt.startswith("EIGENVECTOR")
        if vector and h.sort2 is not None:
            ln, s = h.sort2
            if eigvec or h.eig is not None or not re.search("FREQUENCY|TIME", s.upper()):
                raise self.error(
                    f"SORT2 output ({shown(s.strip())}) is not supported: expected SORT1 "
                    "blocks, one per mode with '$EIGENVALUE = ... MODE = n' (request "
                    "DISP(PUNCH,SORT1))",
                    ln,
                )
        modal = vector and (eigvec or h.eig is not None)
        if not modal:
            return _Segment(False, dt, line)
        if h.output == "complex":
            ln, s = h.output_line
            raise self.error(
                f"complex eigenvectors ({shown(s.strip())}) are not supported: expected "
                "'$REAL OUTPUT' (real modes, e.g. SOL 103); complex modes (SOL 107/110) cannot "
                "be read as a real mode set",
                ln,
            )
        if h.output is None:
            raise self.error(
                f"block '${dt}': expected a '$REAL OUTPUT' line in its header, found none", line
            )
        if h.eig is None:
            raise self.error(
                f"block '${dt}': expected an '$EIGENVALUE = <value>  MODE = <n>' line in its "
                "header, found none",
                line,
            )
        ln, s = h.eig
        mt = _EIG.match(s)
        if mt is None:
            raise self.error(
                f"expected '$EIGENVALUE = <real>  MODE = <integer>', found {shown(s.strip())}", ln
            )
        try:
            eig = parse_float(mt.group(1))
        except FortranFloatError:
            raise self.error(
                f"eigenvalue: expected a real number, found {shown(mt.group(1))}", ln
            ) from None
        return _Segment(True, dt, line, h.subcase, int(mt.group(2)), eig)

    def _close(self, found: tuple[int, str] | None) -> None:
        """Refuse a mode block whose header is followed by no point line."""
        if self.cur < 0:
            return
        s = self.segments[self.cur]
        if s.modal and not s.has_data:
            what = "end of file" if found is None else shown(found[1].rstrip())
            raise self.error(
                f"truncated block: the header of mode {s.mode} (line {s.line}) is followed by "
                f"no point lines; expected '<point id>  G  <T1> <T2> <T3>' lines, found {what}",
                None if found is None else found[0],
            )

    def _same_header_lines(self) -> None:
        """Refuse mode blocks with a ``$SUBCASE ID`` line beside blocks without one: Nastran
        writes it in every block or in none, so one missing is a deleted line, and its mode
        would be read into another subcase."""
        modal = [s for s in self.segments if s.modal]
        with_id = [s for s in modal if s.subcase is not None]
        if not with_id or len(with_id) == len(modal):
            return
        lone = next(s for s in modal if s.subcase is None)
        raise self.error(
            f"the header of mode {lone.mode} has no '$SUBCASE ID' line, but the header at line "
            f"{with_id[0].line} has one (subcase {with_id[0].subcase}): expected one in every "
            "mode's header or in none (header lines deleted?)",
            lone.line,
        )

    # ------------------------------------------------------------------ data lines
    def _data(self, p: _Piece, seg: np.ndarray, unterminated: bool) -> None:
        kind = p.kind
        n = kind.size
        data = (kind == _K_POINT) | (kind == _K_CONT)
        before = np.flatnonzero(data & (seg < 0))
        if before.size:
            i = int(before[0])
            raise self.error(
                f"expected a '$TITLE' header line before the data, found {shown(p.text(i))}",
                p.line0 + i + 1,
            )
        if self.typeless:
            hit = np.flatnonzero(data & np.isin(seg, list(self.typeless)))
            if hit.size:
                i = int(hit[0])
                g = int(seg[i])
                s = self.segments[g]
                heads = ", ".join(
                    "$" + t[1:_DATA_COLS].split("=", 1)[0].strip() for t in self.typeless[g]
                )
                raise self.error(
                    f"the header at line {s.line} ({heads}) names no output: expected a line "
                    "such as '$EIGENVECTOR' or '$DISPLACEMENTS' after '$LABEL' before the data "
                    "lines (header lines deleted?)",
                    p.line0 + i + 1,
                )
        modal = np.zeros(n, dtype=bool)
        if self.modal.size:
            modal[data] = self.modal[seg[data]]
        # -CONT- lines after each non-continuation line.
        noncont = np.flatnonzero(kind != _K_CONT)
        nxt = np.append(noncont[1:], n)
        after = np.zeros(n, dtype=np.int64)
        after[noncont] = nxt - noncont - 1
        lead = noncont[0] if noncont.size else n
        orphan = np.flatnonzero((kind != _K_POINT) & (after > 0))
        orphan = orphan[modal[np.minimum(orphan + 1, n - 1)]] + 1
        if lead > 0 and modal[0]:
            orphan = np.insert(orphan, 0, 0)
        if orphan.size:
            i = int(orphan[0])
            prev = "the start of the file" if p.line0 + i == 0 else "a header or blank line"
            raise self.error(
                f"found a '-CONT-' line after {prev}; expected it after a point line",
                p.line0 + i + 1,
            )
        self._line_lengths(p, modal)
        if unterminated and (modal[-1] or kind[-1] == _K_BLANK):
            self.cut = p.line0 + n  # refused once nothing more particular is found
        rows = np.flatnonzero(modal & (kind == _K_POINT))
        if rows.size == 0:
            return
        pid, code = self._ids(p, rows)
        ncont = after[rows]
        grid = code == 0
        bad = np.flatnonzero(grid & (ncont != 1) | ~grid & (ncont > 1))
        if bad.size:
            k = int(bad[0])
            i = int(rows[k])
            t = _TYPES[code[k]]
            if ncont[k] == 0:
                if i + 1 < n:
                    found = shown(p.text(i + 1))
                else:
                    found = "end of file" if self.after is None else shown(self.after)
                raise self.error(
                    f"missing '-CONT-' line: expected R1 R2 R3 of grid point {pid[k]} on the "
                    f"next line, found {found}",
                    p.line0 + i + 2,
                )
            raise self.error(
                f"point {pid[k]} ({t}): expected {'one' if t == 'G' else 'at most one'} "
                f"'-CONT-' line (real output), found {ncont[k]}",
                p.line0 + i + 1,
            )
        segs = seg[rows]
        self._count(segs, pid, code)
        if self.keep is not None:
            sel = np.isin(pid, self.keep)
            rows, pid, code, ncont, segs = rows[sel], pid[sel], code[sel], ncont[sel], segs[sel]
            if rows.size == 0:
                return
        crow = rows[ncont == 1] + 1
        v1, ok1 = p.fields(rows)
        v2, ok2 = p.fields(crow)
        has = ncont == 1
        vals = np.zeros((rows.size, 6))
        vals[:, :3] = self._values(p, rows, pid, code, 0, v1, ok1)
        cont = self._values(p, crow, pid[has], code[has], 1, v2, ok2)
        vals[has, 3:] = cont
        scalar = code != 0
        extra = scalar[has][:, None] & (cont != 0)
        extra = np.flatnonzero(np.any(extra, axis=1))
        s1 = scalar & np.any(vals[:, 1:3] != 0, axis=1)
        if extra.size or s1.any():
            if s1.any():
                k = int(np.flatnonzero(s1)[0])
                i = int(rows[k])
            else:
                k = int(np.flatnonzero(has)[extra[0]])
                i = int(rows[k]) + 1
            raise self.error(
                f"point {pid[k]} is of type {_TYPES[code[k]]}: expected one value (T1), found "
                f"others in {shown(p.text(i))}",
                p.line0 + i + 1,
            )
        self.acc.append((segs, pid, code, p.line0 + rows + 1, vals))

    def _line_lengths(self, p: _Piece, modal: np.ndarray) -> None:
        """Refuse mode-shape lines with text past column 80 (a punched card has 80)."""
        if p.uniform:
            width = int(p.lengths[0]) - _COUNTER_END
            if width <= 0:
                return
            past = np.ndarray(
                (p.kind.size, width),
                np.uint8,
                buffer=p.flat,
                offset=_COUNTER_END,
                strides=(p.stride, 1),
            )
            long = np.flatnonzero(modal & np.any(past != _SP, axis=1)).tolist()
        else:
            long = np.flatnonzero(p.lengths > _COUNTER_END)
            long = [i for i in long[modal[long]].tolist() if p.text(i)[_COUNTER_END:].strip()]
        if long:
            text = p.text(long[0])
            raise self.error(
                f"expected at most 80 columns (72 of data and the card counter), found "
                f"{len(text)} characters: {shown(text, 100)} (a damaged line?)",
                p.line0 + long[0] + 1,
            )

    def _ids(self, p: _Piece, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point ids (columns 1-10) and type codes (column 18) of point lines."""
        h = np.ascontiguousarray(p.m[rows, :18].T).T  # columns contiguous
        k = rows.size
        pid = np.zeros(k, dtype=np.int64)
        ok = np.ones(k, dtype=bool)
        was_digit = np.zeros(k, dtype=bool)
        for j in range(10):
            # Right-aligned: blanks then digits, so a digit is never followed by a blank.
            dj = h[:, j] - np.uint8(ord("0"))
            dig = dj <= 9
            sp = h[:, j] == _SP
            ok &= dig | sp
            ok &= ~(was_digit & sp)
            was_digit = dig
            pid *= 10
            pid += np.where(dig, dj, 0)
        ok &= was_digit
        code = _TYPE_CODE[h[:, 17]]
        gap = np.ones(k, dtype=bool)
        for j in range(10, 17):
            gap &= h[:, j] == _SP
        bad = np.flatnonzero(~ok | (code == 255) | ~gap)
        if bad.size:
            k = int(bad[0])
            i = int(rows[k])
            text = p.text(i)
            if p.lengths[i] < 18:
                what = (
                    f"expected a point line '<id> <type> <T1> <T2> <T3>', found only "
                    f"{int(p.lengths[i])} characters (truncated?)"
                )
            elif not ok[k]:
                what = (
                    f"columns 1-10: expected a point id (right-aligned integer), found "
                    f"{text[:10]!r}"
                )
            elif not gap[k]:
                what = f"columns 11-17: expected blanks, found {text[10:17]!r}"
            else:
                what = f"column 18: expected point type G, S or E, found {text[17:18]!r}"
            raise self.error(f"{what} (line {shown(text)})", p.line0 + i + 1)
        return pid, code

    def _values(self, p: _Piece, rows, pid, code, which: int, vals, ok) -> np.ndarray:
        """The three reals of ``rows`` (k, 3), given the fast path's ``vals`` and ``ok``.

        Fields the fast path did not take are blank (allowed only where a scalar point has no
        value) or go through the general Fortran parser, which names any non-number.
        """
        if ok.all():
            return vals
        out = vals.copy()
        bad = np.flatnonzero(~ok.reshape(-1))
        f = p.m[rows[bad // 3]].reshape(bad.size, -1)
        f = f[
            np.arange(bad.size)[:, None],
            (_FIELD_START + (bad % 3) * _FIELD_W)[:, None] + np.arange(_FIELD_W)[None, :],
        ]
        blank = np.all(f == _SP, axis=1)
        # A grid needs all six values, a scalar point its T1; its other blanks read as zero.
        need = (code[bad // 3] == 0) | ((bad % 3 == 0) & (which == 0))
        missing = np.flatnonzero(blank & need)
        if missing.size:
            raise self._field_error(p, rows, pid, which, int(bad[missing[0]]), "a blank field")
        # A field the line ends inside was cut (Nastran's fields are right-aligned, so a line
        # without its trailing blanks still ends where its last field does).
        cut = ~blank & (p.lengths[rows[bad // 3]] < _FIELD_START + (bad % 3 + 1) * _FIELD_W)
        if cut.any():
            k = int(np.flatnonzero(cut)[0])
            text = f[k].tobytes().decode("latin-1").strip()
            raise self._field_error(p, rows, pid, which, int(bad[k]), shown(text))
        flat = out.reshape(-1)
        flat[bad[blank]] = 0.0
        take = np.flatnonzero(~blank)
        try:
            flat[bad[take]] = parse_char_matrix(f[take])
        except FortranFloatError as e:
            j = int(bad[take[e.index]])
            raise self._field_error(p, rows, pid, which, j, shown(e.text)) from None
        return out

    def _field_error(self, p, rows, pid, which, j, found) -> ReadError:
        k, c = divmod(j, 3)
        i = int(rows[k])
        a = _FIELD_START + c * _FIELD_W
        short = ""
        if p.lengths[i] < a + _FIELD_W:
            short = f" (the line has only {int(p.lengths[i])} characters: truncated?)"
        return self.error(
            f"point {pid[k]}, {_NAMES[which][c]} in columns {a + 1}-{a + _FIELD_W}: expected a "
            f"number, found {found}{short}",
            p.line0 + i + 1,
        )

    def _count(self, segs, pid, code) -> None:
        """Count and fingerprint every point of every mode (before any points= filter)."""
        cut = np.flatnonzero(np.diff(segs)) + 1
        starts = np.concatenate(([0], cut))
        h = (pid.astype(np.uint64) * _MIX1) ^ (code.astype(np.uint64) * _MIX2)
        h ^= h >> np.uint64(29)
        sums = np.add.reduceat(h, starts)
        counts = np.diff(np.append(starts, segs.size))
        for s, c, f in zip(segs[starts].tolist(), counts.tolist(), sums.tolist(), strict=True):
            g = self.segments[s]
            g.has_data = True
            g.n_points += c
            g.fingerprint = (g.fingerprint + f) & 0xFFFFFFFFFFFFFFFF

    # ------------------------------------------------------------------ assembly
    def finish(self, prov: Provenance) -> list[ModeSet]:
        self._close(None)
        self._same_header_lines()
        if self.cut is not None:
            raise self.error(
                "the file ends in this line, without a line break: expected every line to end "
                "with one, as Nastran writes them (the file was cut short?)",
                self.cut,
            )
        modes: dict[tuple, dict] = {}
        for sid, s in enumerate(self.segments):
            if not s.modal:
                continue
            key = (s.subcase, s.mode)
            m = modes.get(key)
            if m is None:
                modes[key] = {"segs": [sid], "eig": s.eigenvalue, "line": s.line}
                continue
            if s.eigenvalue != m["eig"]:
                raise self.error(
                    f"subcase {s.subcase}, mode {s.mode}: eigenvalue {s.eigenvalue!r} differs "
                    f"from {m['eig']!r} on the header at line {m['line']}",
                    s.line,
                )
            m["segs"].append(sid)
        if not modes:
            seen = sorted({s.datatype for s in self.segments if s.datatype})
            found = ", ".join(f"'${d}'" for d in seen) if seen else "no such header"
            raise self.error(
                "no real eigenvectors found: expected '$EIGENVECTOR' blocks (or "
                f"'$DISPLACEMENTS' with '$EIGENVALUE =') with '$REAL OUTPUT', found {found}"
            )
        if self.acc:
            cols = [np.concatenate(c) for c in zip(*self.acc, strict=True)]
        else:
            cols = [
                np.zeros(0, np.int64),
                np.zeros(0, np.int64),
                np.zeros(0, np.uint8),
                np.zeros(0, np.int64),
                np.zeros((0, 6)),
            ]
        self.acc = []
        seg_a, pid_a, code_a, line_a, vals_a = cols
        by_subcase: dict = {}
        for (sc, mode), m in modes.items():
            parts = [
                slice(np.searchsorted(seg_a, s, "left"), np.searchsorted(seg_a, s, "right"))
                for s in m["segs"]
            ]

            def take(a, parts=parts):
                return a[parts[0]] if len(parts) == 1 else np.concatenate([a[p] for p in parts])

            rec = {
                "mode": mode,
                "eig": m["eig"],
                "line": m["line"],
                "n": sum(self.segments[s].n_points for s in m["segs"]),
                "fp": sum(self.segments[s].fingerprint for s in m["segs"]) & 0xFFFFFFFFFFFFFFFF,
                "pid": take(pid_a),
                "code": take(code_a),
                "lines": take(line_a),
                "vals": take(vals_a),
            }
            by_subcase.setdefault(sc, []).append(rec)
        del cols, seg_a, pid_a, code_a, line_a, vals_a
        return [self._assemble(sc, recs, prov) for sc, recs in by_subcase.items()]

    def _assemble(self, subcase, recs, prov) -> ModeSet:
        ref = recs[0]
        rpid = ref["pid"]
        order = np.argsort(rpid, kind="stable")
        spid = rpid[order]
        dup = np.flatnonzero(spid[1:] == spid[:-1])
        if dup.size:
            a, b = order[dup[0]], order[dup[0] + 1]
            raise self.error(
                f"subcase {subcase}, mode {ref['mode']}: point {spid[dup[0]]} given twice "
                f"(first on line {ref['lines'][a]})",
                int(ref["lines"][b]),
            )
        grid = ref["code"] == 0
        per_point = np.where(grid, 6, 1)
        comp = np.where(grid[:, None], np.arange(1, 7)[None, :], 0)
        mask = grid[:, None] | (np.arange(6) == 0)[None, :]
        dofs = np.column_stack([np.repeat(rpid, per_point), comp[mask]])
        shapes = np.empty((dofs.shape[0], len(recs)))
        cols = []  # per mode: its rows of values in the reference's point order
        for r in recs:
            pid = r["pid"]
            if r["n"] != ref["n"] or r["fp"] != ref["fp"]:
                self._differ(subcase, ref, r)
            if np.array_equal(pid, rpid):
                idx = slice(None)
            else:
                o = np.argsort(pid, kind="stable")
                if not np.array_equal(pid[o], spid):
                    self._differ(subcase, ref, r)
                idx = o[np.argsort(order, kind="stable")]
            code = r["code"][idx]
            if not np.array_equal(code, ref["code"]):
                k = int(np.flatnonzero(code != ref["code"])[0])
                raise self.error(
                    f"subcase {subcase}: point {rpid[k]} is of type {_TYPES[code[k]]} in mode "
                    f"{r['mode']} but of type {_TYPES[ref['code'][k]]} in mode {ref['mode']}",
                    int(r["lines"][idx][k]),
                )
            cols.append((r["vals"], idx))
        _fill(shapes, cols, mask, per_point)
        for r in recs:
            r["vals"] = None
        types = np.array([_TYPES[c] for c in ref["code"].tolist()], dtype="<U1")
        return ModeSet(
            point_ids=rpid,
            point_types=types,
            dofs=dofs,
            shapes=shapes,
            mode_ids=np.array([r["mode"] for r in recs], dtype=np.int64),
            eigenvalues=np.array([r["eig"] for r in recs]),
            generalized_mass=None,
            generalized_stiffness=None,
            subcase=subcase,
            normalization="unknown",
            provenance=prov,
        )

    def _differ(self, subcase, ref, r):
        lost = np.setdiff1d(ref["pid"], r["pid"])
        extra = np.setdiff1d(r["pid"], ref["pid"])
        parts = [f"{r['n']} points where mode {ref['mode']} has {ref['n']}"]
        if lost.size:
            parts.append(f"missing {listed(lost)}")
        if extra.size:
            parts.append(f"extra {listed(extra)}")
        if not lost.size and not extra.size:
            u, c = np.unique(r["pid"], return_counts=True)
            if np.any(c > 1):
                parts.append(f"given twice: {listed(u[c > 1])}")
            else:
                parts.append("the differing points lie outside the points= selection")
        raise self.error(
            f"subcase {subcase}, mode {r['mode']}: the points differ from mode {ref['mode']} "
            f"(expected the same points in every mode; found {'; '.join(parts)})",
            r["line"],
        )


def _counter_values(words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Card counters given as 8-byte words (columns 73-80): their values, where each is a
    right-aligned integer, and where it overflowed (eight asterisks)."""
    b = np.ascontiguousarray(words, dtype="<u8").view(np.uint8).reshape(-1, 8)
    d = b - np.uint8(ord("0"))  # wraps below '0', so "is a digit" is d <= 9
    dig = d <= 9
    lead = np.cumsum(dig, axis=1) == 0  # the columns before the first digit
    ok = dig[:, -1] & np.all(dig | lead & (b == _SP), axis=1)
    value = np.where(dig, d, 0).astype(np.int64) @ _POW8
    return value, ok, np.all(b == ord("*"), axis=1)


def _is_title(text: str) -> bool:
    return text[:1] == "$" and text[1:].lstrip().upper().startswith("TITLE")


def _fill(shapes: np.ndarray, cols: list, mask: np.ndarray, per_point: np.ndarray) -> None:
    """Write each mode's (points, 6) values (rows ``idx`` of them, in order) into its column
    of ``shapes``, the DOFs of ``mask``; a band of points at a time: each mode's band is
    copied into one row of a small buffer, which is written into the band of ``shapes``
    transposed, in one assignment."""
    n = mask.shape[0]
    step = max(64, _BAND_VALUES // max(6 * len(cols), 1))
    dof0 = np.concatenate(([0], np.cumsum(per_point)))
    buf = np.empty((len(cols), 6 * min(step, n)))
    for p0 in range(0, n, step):
        p1 = min(p0 + step, n)
        r0, r1 = int(dof0[p0]), int(dof0[p1])
        t = buf[:, : r1 - r0]
        m = mask[p0:p1]
        full = bool(m.all())
        for j, (vals, idx) in enumerate(cols):
            v = vals[p0:p1] if isinstance(idx, slice) else vals[idx[p0:p1]]
            t[j] = v.reshape(-1) if full else v[m]
        shapes[r0:r1] = t.T


@dataclasses.dataclass
class _Piece:
    """One piece of the file: its bytes, line bounds and character matrix."""

    b: memoryview
    starts: np.ndarray
    ends: np.ndarray
    lengths: np.ndarray
    m: np.ndarray
    kind: np.ndarray
    line0: int
    flat: np.ndarray  # the 1-d array ``m`` lies in, row ``i`` at ``i * stride``
    stride: int
    uniform: bool  # lines of one length: ``m`` is a view of the text

    def text(self, i: int) -> str:
        return bytes(self.b[self.starts[i] : self.ends[i]]).decode("latin-1")

    def fields(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fast-path values and where they hold, (k, 3) each, of the three fields of ``rows``.

        The rows are copied out of the text whole (one contiguous copy each, cheaper than
        gathering the words one by one), and each field is read as three words of the copy
        (see :func:`._fortran.parse_e18_words`).
        """
        if not rows.size:
            return np.empty((0, 3)), np.empty((0, 3), dtype=bool)
        n = self.m.shape[0]
        text = np.ndarray((n, _WORDS_END), np.uint8, buffer=self.flat, strides=(self.stride, 1))
        lines = text[rows]
        words = [
            np.ndarray(
                (rows.size, 3),
                "<u8",
                buffer=lines,
                offset=_FIELD_START + off,
                strides=(_WORDS_END, _FIELD_W),
            )
            for off in (0, 5, 13)
        ]
        return parse_e18_words(*words)


def _matrix(arr: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> tuple:
    """The first 72 columns of every line as an (n, 72) uint8 matrix, blank padded.

    Lines of one length, as Nastran writes them, give a strided view of ``arr`` (no copy).
    Also returns the 1-d array the matrix lies in and its row stride: row ``i`` starts at
    ``i * stride`` and at least ``_WORDS_END`` bytes of each row can be read.
    """
    n = starts.size
    w = _DATA_COLS
    if n and lengths[0] >= w and np.all(lengths == lengths[0]):
        stride = int(starts[1] - starts[0]) if n > 1 else int(lengths[0]) + 1
        if (
            stride >= _WORDS_END
            and np.all(np.diff(starts) == stride)
            and int(starts[-1]) + stride <= arr.size
        ):
            return arr[: n * stride].reshape(n, stride)[:, :w], arr, stride
    full = np.full((n, _WORDS_END), _SP, dtype=np.uint8)
    m = full[:, :w]
    cols = np.arange(w)
    for a in range(0, n, _BATCH):
        st = starts[a : a + _BATCH]
        ln = np.minimum(lengths[a : a + _BATCH], w)
        valid = cols[None, :] < ln[:, None]
        idx = st[:, None] + cols[None, :]
        m[a : a + _BATCH][valid] = arr[idx[valid]]
    return m, full.reshape(-1), _WORDS_END


def _line_ends(arr: np.ndarray) -> np.ndarray:
    """Positions of the line feeds of ``arr`` (which ends with one).

    When every line has the length of the first, as Nastran writes them, the positions follow
    from that length once a count confirms there are no others.
    """
    head = np.flatnonzero(arr[:256] == _LF)
    if head.size:
        s = int(head[0]) + 1
        if s > 1 and arr.size % s == 0:
            k = arr.size // s
            if bool(np.all(arr[s - 1 :: s] == _LF)) and int(np.count_nonzero(arr == _LF)) == k:
                return np.arange(s - 1, arr.size, s, dtype=np.int64)
    return np.flatnonzero(arr == _LF)


def _cut(buf, lo: int = 0, hi: int | None = None) -> int:
    """Where to end a piece ``buf[lo:hi]``: before its last complete point line.

    Every piece then holds whole header runs and every point line with its ``-CONT-`` lines.
    Returns ``lo`` when the piece has no such line (read more before parsing).
    """
    hi = len(buf) if hi is None else hi
    end = buf.rfind(b"\n", lo, hi)
    while end > lo:
        start = buf.rfind(b"\n", lo, end) + 1 or lo
        line = buf[start:end].rstrip(b"\r")
        if line.strip() and not line.startswith((b"$", b"-CONT-")):
            return start
        end = start - 1
    return lo


def _first_line(buf, lo: int, hi: int) -> str:
    end = buf.find(b"\n", lo, hi)
    return bytes(buf[lo : hi if end < 0 else end]).rstrip(b"\r").decode("latin-1")


def _map_pieces(buf):
    """Pieces (memoryviews) of the file's bytes that end before a point line, so none splits a
    mode's lines, each with the line after it (None at the end); views of the map, cut where
    a reading in blocks of ``_CHUNK_BYTES`` would cut them."""
    n = len(buf)
    pos = block_end = 0
    while block_end < n:
        block_end = min(block_end + _CHUNK_BYTES, n)
        cut = _cut(buf, pos, block_end)
        if cut > pos:
            yield memoryview(buf)[pos:cut], _first_line(buf, cut, block_end)
            pos = cut
    if pos < n:
        yield memoryview(buf)[pos:n], None


def read(source, *, points=None) -> list[ModeSet]:
    """Read the real eigenvectors of a Nastran punch file, one mode set per subcase.

    Parameters
    ----------
    source : path or text buffer
        The ``.pch`` file (80-column lines, LF or CRLF).
    points : sequence of int, optional
        Keep only these point ids; memory then grows with what is kept, not with the file.

    Returns
    -------
    list of ModeSet
        In file order of the subcases.  ``shapes`` is (n_dof, n_modes) float64 with six DOFs
        per grid point and one (component 0) per scalar or extra point;
        ``generalized_mass`` is None and ``normalization`` is ``"unknown"`` (a punch file does
        not say); ``eigenvalues`` in (rad/s)**2 as printed on the ``$EIGENVALUE =`` headers.

    Raises
    ------
    ReadError
        Naming the file and line: complex or SORT2 eigenvectors, a truncated block, a field
        that is not a number, a missing ``-CONT-`` line, or modes whose points differ.
    """
    keep = point_filter(points)
    with MappedInput(source) as inp:
        parser = _Parser(inp.name, keep)
        for piece, after in _map_pieces(inp.buf):
            parser.feed(piece, after)
            del piece  # no view of the map may outlive the loop
        digest = inp.sha256
    return parser.finish(Provenance(inp.name, digest, "punch"))


_SNIFF_TITLE = re.compile(r"^\$TITLE\s*=", re.MULTILINE)
_SNIFF_KIND = re.compile(
    r"^\$(EIGENVECTOR|DISPLACEMENTS|REAL OUTPUT|REAL-IMAGINARY OUTPUT|MAGNITUDE-PHASE OUTPUT)",
    re.MULTILINE,
)


def _sniff(head: str) -> bool:
    return bool(_SNIFF_TITLE.search(head) and _SNIFF_KIND.search(head))


register(
    "punch",
    ("pch", "punch"),
    read,
    sniff=_sniff,
    description="Nastran punch file, real eigenvectors (SORT1)",
)
