"""The block scanner of the f06 reader: eigenvector headers and the point lines they own.

The file is scanned in blocks of whole lines (:data:`_CHUNK` bytes).  Per block, every line is
classified at once with numpy: a vector data line has a fixed signature in columns 1-26, tested
as 8-byte words, which also give the point id.  The other lines are joined into one short text
in which the regular expressions find the headers, the ``EIGENVALUE =`` and ``SUBCASE`` labels
and the eigenvalue-table titles; the page context of each header (the walk of
:func:`page_context`) is computed with arrays over the block's lines.  Each data line is given
to the last header before it unless a line of other text lies between.  The six fields of the
data lines are cut out as two 8-byte words each and converted together
(:func:`.._fortran.parse_field_words`), columns past the end of a line taken as blank.  With a
point filter the lines of other points are dropped before their fields are cut out, so memory
follows what is kept.
"""

from __future__ import annotations

import operator
import re

import numpy as np

from ...errors import FortranFloatError, ReadError
from .._fortran import parse_field_words, parse_float

# An integer that int() converts and int64 holds: at most 18 digits, not followed by another.
_INT = rb"(\d{1,18})(?!\d)"
_VEC = re.compile(rb"R E A L   E I G E N V E C T O R   N O \. *" + _INT)
_CPLX = re.compile(rb"C O M P L E X   E I G E N V E C T O R")
_EIGTAB = re.compile(rb"R E A L   E I G E N V A L U E S")
_PTID = re.compile(rb"POINT ID\.")
_HARM = re.compile(rb"HARMONIC +POINT-ID")  # NASTRAN-95 fluid harmonics under a vector header
_EIGVAL = re.compile(rb"EIGENVALUE = *(\S+)")
_SUBCASE = re.compile(rb"\bSUBCASE +" + _INT)
_TITLE = re.compile(rb"(?:\b[A-Z] ){3,}[A-Z]\b")  # a spaced title: "F O R C E S"
_VEC_LETTERS = b"REALEIGENVECTORNO"
_NUM = rb"-?\d+\.\d*(?:E[-+]?\d+|[-+]\d+)?\*?"
# A line of an eigenvalue-table row: two integers and five numbers.
_TABLE_ROW = re.compile(rb" +\d+ +\d+(?: +" + _NUM + rb"){5}[ \t\r]*$")
_DIGIT = np.zeros(256, dtype=bool)
_DIGIT[48:58] = True
_SPACE_OR_DIGIT = _DIGIT.copy()
_SPACE_OR_DIGIT[32] = True
_ORPHAN_WALK = 16  # lines walked up from point lines that no header owns

_COMPONENTS = ("T1", "T2", "T3", "R1", "R2", "R3")
_FIRST_FIELD = 26  # 0-based column where the T1 field starts
_FIELD_W = 15
_LINE_W = _FIRST_FIELD + 6 * _FIELD_W  # 116: end of the R3 field
_CHUNK = 1 << 21  # bytes per block: bounds the temporary arrays
_G, _S, _E = (ord(c) for c in "GSE")
_SP = 32
_TYPE_NAMES = np.array(["G", "S", "E"], dtype="<U1")
_TYPE_INDEX = np.zeros(256, dtype=np.intp)
_TYPE_INDEX[[_G, _S, _E]] = [0, 1, 2]


def _line_of(buf, pos: int, cache: list) -> int:
    """1-based line number of byte ``pos``; ``cache`` is ``[last_pos, last_line]`` (monotone)."""
    last_pos, last_line = cache
    if pos < last_pos:
        last_pos, last_line = 0, 1
    seg = np.frombuffer(buf, dtype=np.uint8, count=pos - last_pos, offset=last_pos)
    line = last_line + int(np.count_nonzero(seg == 10))
    del seg  # no view of a memory map may outlive the call (the map is closed later)
    cache[0], cache[1] = pos, line
    return line


def _lines_after(buf, pos: int):
    """Yield ``(start, text)`` of the lines after the line holding ``pos``."""
    p = buf.find(b"\n", pos)
    n = len(buf)
    while 0 <= p < n - 1:
        start = p + 1
        p = buf.find(b"\n", start)
        end = n if p < 0 else p
        yield start, bytes(buf[start:end]).rstrip(b"\r")
        if p < 0:
            return


def _page_context(buf, pos: int) -> tuple[int | None, bytes | None]:
    """``(subcase, eigenvalue text)`` printed above the header line at ``pos``.

    Walks back over the few lines above the header: the ``EIGENVALUE =`` line and the page's
    label line (the one starting with carriage control ``0``), which ends with ``SUBCASE n``
    when Nastran prints a subcase.
    """
    start = buf.rfind(b"\n", 0, pos) + 1
    own = bytes(buf[start:pos])
    eig = None
    m = _EIGVAL.search(own)
    if m:
        eig = m.group(1)
    region = bytes(buf[max(0, start - 700) : start])
    lines = region.split(b"\n")
    if start > 700:
        lines = lines[1:]  # the first piece may be a partial line
    subcase = None
    for raw in reversed(lines[-8:]):
        line = raw.rstrip(b"\r")
        if eig is None:
            m = _EIGVAL.search(line)
            if m and b"COMPLEX" not in line and b"TRIAL" not in line:
                eig = m.group(1)
                continue
        if line.startswith(b"0"):
            m = _SUBCASE.search(line)
            if m:
                subcase = int(m.group(1))
            break
        if line.startswith(b"1") or _looks_like_data(line):
            break
    return subcase, eig


def page_lines(buf, pos: int) -> list[bytes]:
    """The header line at ``pos`` and the lines above it that belong to its header: up to,
    not including, the page's label line (``0``), a page top (``1``) or a data line, at most
    :data:`_WINDOW` lines."""
    start = buf.rfind(b"\n", 0, pos) + 1
    stop = buf.find(b"\n", pos)
    out = [bytes(buf[start : len(buf) if stop < 0 else stop]).rstrip(b"\r")]
    for _ in range(_WINDOW):
        if start == 0:
            break
        prev = buf.rfind(b"\n", 0, start - 1) + 1
        line = bytes(buf[prev : start - 1]).rstrip(b"\r")
        start = prev
        if line[:1] in (b"0", b"1") or _looks_like_data(line):
            break
        out.append(line)
    return out


def orphan_error(buf, name: str, pos: int, line: int) -> ReadError | None:
    """Why the point lines from byte ``pos`` (line ``line``), which no eigenvector header
    owns, are an error; None when they stand under another table's title.

    Walks up from them to the previous point line, the page's label line (``0``) or its top
    (``1``), at most :data:`_ORPHAN_WALK` lines.  The nearest spaced title decides: an
    eigenvector header (the lines are separated from it by other text), a damaged one (its
    letters nearly those of ``R E A L   E I G E N V E C T O R   N O .``), or another table's
    title (no error).  With no title at all, the header line was deleted.
    """
    import difflib  # here: only a file with point lines outside the vectors needs it

    start, seen = pos, []
    for back in range(1, _ORPHAN_WALK + 1):
        if start == 0:
            break
        prev = buf.rfind(b"\n", 0, start - 1) + 1
        text = bytes(buf[prev : start - 1]).rstrip(b"\r")
        start = prev
        if _looks_like_data(text):
            break
        if text.strip():
            seen.append((line - back, text))
            if text[:1] in (b"0", b"1"):
                break  # the page's label line or its top: the title lies below
    for k, (ln, text) in enumerate(seen):
        m = _VEC.search(text)
        if m is not None:
            between = [t for _, t in seen[:k] if not _PTID.search(t)]
            found = between[-1].strip().decode("latin-1")[:60] if between else ""
            return ReadError(
                f"point lines under eigenvector {int(m.group(1))}'s header (line {ln}) but "
                f"separated from it by {found!r}: expected only the column heads ('POINT ID.  "
                " TYPE   T1 ...') between a header and its point lines",
                path=name,
                line=line,
            )
        t = _TITLE.search(text)
        if t is None:
            continue
        if _CPLX.search(text):
            return None  # complex vectors, ignored next to real ones
        letters = bytes(c for c in text[t.start() :] if 65 <= c <= 90)
        if difflib.SequenceMatcher(None, _VEC_LETTERS, letters).ratio() >= 0.85:
            return ReadError(
                f"point lines under a damaged eigenvector header "
                f"{text.strip().decode('latin-1')[:70]!r} (line {ln}): expected 'R E A L   E I "
                "G E N V E C T O R   N O .  n'",
                path=name,
                line=line,
            )
        return None
    return ReadError(
        "point lines under no table title: expected a header such as 'R E A L   E I G E N V "
        "E C T O R   N O .  n' above them (a deleted or damaged header line?)",
        path=name,
        line=line,
    )


_ECHO = re.compile(rb"C A S E    C O N T R O L ")
_ECHO_SUBCASE = re.compile(rb"(?m)^ +\d+ +SUBCASE +" + _INT)
_ECHO_END = re.compile(rb"I N P U T   B U L K|BEGIN +BULK|S O R T E D   B U L K")
_ECHO_BYTES = 1 << 20  # how far the case control echo may reach


def echoed_subcases(buf) -> list[int]:
    """The subcases of the case control echo, in order (empty when the file prints none)."""
    m = _ECHO.search(buf, 0, _ECHO_BYTES)
    if m is None:
        return []
    end = _ECHO_END.search(buf, m.end(), m.end() + _ECHO_BYTES)
    stop = m.end() + _ECHO_BYTES if end is None else end.start()
    return [int(x.group(1)) for x in _ECHO_SUBCASE.finditer(buf, m.end(), stop)]


def _looks_like_data(line: bytes) -> bool:
    return (
        len(line) > _FIRST_FIELD
        and line[:1] == b" "
        and line[1:14].strip().isdigit()
        and line[14:20] == b"      "
        and line[20:21].isupper()
    )


def _word(text: bytes) -> np.uint64:
    """Little-endian 8-byte word of ``text`` (first character in the lowest byte)."""
    return np.uint64(int.from_bytes(text.ljust(8, b"\0"), "little"))


def _sig_words() -> tuple:
    """(mask, blanks) of words 1-3 for the blank columns 15-20 and 22-26 (1-based)."""
    out = []
    for w in (1, 2, 3):
        cols = [c - 8 * w for c in [*range(14, 20), *range(21, 26)] if 8 * w <= c < 8 * w + 8]
        m = sum(0xFF << (8 * c) for c in cols)
        out.append((np.uint64(m), np.uint64(m & 0x2020202020202020)))
    return tuple(out)


_SIG = _sig_words()
_X30 = _word(b"0" * 8)
_ADD76 = _word(b"\x76" * 8)
_HI = _word(b"\x80" * 8)
_PID_A = _word(b"\0" + b"\x80" * 7)  # columns 2-8 of the point id, in word 0
_PID_B = _word(b"\x80" * 6)  # columns 9-14, in word 1
_LAST_B = _word(b"\0" * 5 + b"\x80")  # column 14: the last digit
_BYTE = np.uint64(0xFF)
_SP_BYTE = np.uint64(_SP)
_U7, _U8, _U16, _U56 = (np.uint64(k) for k in (7, 8, 16, 56))
_PAIRS = (
    (np.uint64(0x00FF00FF00FF00FF), np.uint64(100 * 65536 + 1), _U16),
    (np.uint64(0x0000FFFF0000FFFF), np.uint64(10000 * 2**32 + 1), np.uint64(32)),
)
_BAND = 1024  # point rows per band when the vectors are written into the mode-shape matrix
_PAD = 128  # blank bytes after a block, so fixed-width windows never run past its end
_SUBCASE_AT = re.compile(rb"SUBCASE +" + _INT)
_WINDOW = 7  # lines above a header that may hold its EIGENVALUE = and label lines
_NONE = np.iinfo(np.int64).min  # "no subcase printed" in the subcase arrays
_WORD_CHAR = np.zeros(256, dtype=bool)  # \w for bytes
_WORD_CHAR[[*range(48, 58), *range(65, 91), *range(97, 123), 95]] = True


def _digits8(x: np.ndarray) -> np.ndarray:
    """Integers of 8 digit values (0-9) per word, the most significant in the lowest byte."""
    x = (x * np.uint64(10 * 256 + 1)) >> _U8
    for mask, mul, shift in _PAIRS:
        x = ((x & mask) * mul) >> shift
    return x


def _hits(pattern: re.Pattern, text: bytes, group: int | None = None) -> tuple:
    """Start offsets of the matches of ``pattern`` in ``text`` (int64), and the text of their
    ``group`` (a list of bytes) when one is asked for."""
    ms = list(pattern.finditer(text))
    pos = np.fromiter(map(re.Match.start, ms), dtype=np.int64, count=len(ms))
    return pos if group is None else (pos, list(map(operator.itemgetter(group), ms)))


def _ints(texts: list) -> np.ndarray:
    """int64 values of digit strings; the few distinct ones are each converted once."""
    memo = {t: int(t) for t in set(texts)}
    return np.fromiter(map(memo.__getitem__, texts), dtype=np.int64, count=len(texts))


def _rows(c: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(n, width) copy of ``c[s : s + width]`` for each ``s`` in ``starts``."""
    win = np.lib.stride_tricks.as_strided(c, (c.size - width + 1, width), (1, 1), writeable=False)
    return win[starts]


def _data_lines(g: np.ndarray, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which lines are eigenvector data lines, and their point ids.

    ``g`` holds the first 32 columns of each line.  A data line has a blank first column, the
    point id right-aligned in columns 2-14, blanks in 15-20, an upper-case letter (the type) in
    column 21, blanks in 22-26, and more after column 26.
    """
    w = g.view("<u8")
    a, b = w[:, 0], w[:, 1]
    ok = (lens > _FIRST_FIELD) & ((a & _BYTE) == _SP_BYTE)
    for k, (mask, blanks) in enumerate(_SIG, start=1):
        ok &= (w[:, k] & mask) == blanks
    t = g[:, 20]
    ok &= (t >= 65) & (t <= 90)
    # Point id: a byte is a digit when neither (b ^ '0') nor that + 0x76 reaches 0x80.
    ta, tb = a ^ _X30, b ^ _X30
    nda = ((ta + _ADD76) | ta) & _PID_A  # 0x80 in the bytes that are not digits
    ndb = ((tb + _ADD76) | tb) & _PID_B
    fulla, fullb = (nda >> _U7) * _BYTE, (ndb >> _U7) * _BYTE
    # The non-digits must be blanks (0x10 after the xor) and lie left of every digit.
    ok &= (ta & fulla) == (fulla & _word(b"\x10" * 8))
    ok &= (tb & fullb) == (fullb & _word(b"\x10" * 8))
    da, db = ~nda & _PID_A, ~ndb & _PID_B
    ok &= ((da << _U8) & nda) == 0
    ok &= ((db << _U8) & ndb) == 0
    ok &= ((da >> _U56) & ndb) == 0
    ok &= (ndb & _LAST_B) == 0
    pid = _digits8(ta & ~fulla & _word(b"\0" + b"\xff" * 7)) * np.uint64(10**6) + _digits8(
        (tb & ~fullb & _word(b"\xff" * 6)) << _U16
    )
    return ok, pid.view(np.int64)


def _fields(cp: np.ndarray, st: np.ndarray, ln: np.ndarray) -> tuple:
    """The two words of each of the six value fields of the lines at ``st`` (length ``ln``):
    (n, 6) uint64 views, and the number of columns of each line from the first field on."""
    r = _rows(cp, st + _FIRST_FIELD, 6 * _FIELD_W + 8)
    n = st.size
    w0 = np.ndarray((n, 6), "<u8", buffer=r, strides=(r.shape[1], _FIELD_W))
    w1 = np.ndarray((n, 6), "<u8", buffer=r, offset=8, strides=(r.shape[1], _FIELD_W))
    return w0, w1, ln - _FIRST_FIELD


class _Scan:
    """Accumulates the eigenvector headers and the data rows they own, block by block."""

    def __init__(self, buf, name: str, keep: np.ndarray | None):
        self.buf, self.name, self.keep = buf, name, keep
        self.hdr: list[tuple] = []  # per block: (pos, line, mode, subcase, eigenvalue) arrays
        self.parts: list[tuple] = []
        self.counts: list[tuple] = []  # (header indices, rows) per block, before the filter
        self.eigtab: list[tuple[int, int]] = []  # (pos, line) of eigenvalue-table headers
        self.table_rows: list[int] = []  # lines that look like eigenvalue-table rows
        self.n_headers = 0
        self.last_header_line = -1  # global 0-based line of the last header seen
        self.last_other_line = -1  # ... of the last line of other text
        self.line0 = 0
        self.eig_cache: dict = {}
        self.orphans: list[tuple[int, int]] = []  # (pos, line) of point lines owned by no header
        self.prev_data = False  # whether the last line of the previous block is a data line

    def run(self):
        buf, n = self.buf, len(self.buf)
        a = np.frombuffer(buf, dtype=np.uint8) if n else np.empty(0, np.uint8)
        pos = 0
        while pos < n:
            end = min(pos + _CHUNK, n)
            if end < n:
                nl = buf.rfind(b"\n", pos, end)
                if nl < 0:
                    nl = buf.find(b"\n", end)
                end = n if nl < 0 else nl + 1
            self._block(a, pos, end)
            pos = end
        del a  # no view of a memory map may outlive the scan
        h = [
            np.concatenate([b[i] for b in self.hdr]) if self.hdr else np.empty(0) for i in range(5)
        ]
        self.h_pos, self.h_line, self.h_mode, self.h_sub = (x.astype(np.int64) for x in h[:4])
        self.h_eig = h[4].astype(np.float64)
        return self

    @property
    def last_line(self) -> int:
        """The line number of the file's last line with text (0 for a blank file)."""
        buf, end, newlines = self.buf, len(self.buf), 0
        ends_nl = bytes(buf[-1:]) == b"\n"
        while end > 0:  # back over the trailing blank lines, 64 KB at a time
            start = max(0, end - (1 << 16))
            tail = bytes(buf[start:end])
            text = tail.rstrip()
            if text:
                newlines += tail.count(b"\n", len(text))
                return self.line0 - (newlines - ends_nl)
            newlines += tail.count(b"\n")
            end = start
        return 0

    def _eigenvalue(self, text: bytes, line: int) -> float:
        v = self.eig_cache.get(text)
        if v is None:
            try:
                v = self.eig_cache[text] = parse_float(text)
            except FortranFloatError:
                raise ReadError(
                    f"EIGENVALUE =: expected a number, found {text.decode('latin-1')!r}",
                    path=self.name,
                    line=line,
                ) from None
        return v

    def _block(self, a: np.ndarray, pos: int, end: int):
        c = a[pos:end]
        nl = np.flatnonzero(c == 10)
        starts = np.empty(nl.size + 1, dtype=np.int64)
        starts[0] = 0
        starts[1:] = nl + 1
        if starts[-1] == c.size:
            starts = starts[:-1]
        nlines = starts.size
        nxt = np.empty(nlines, dtype=np.int64)  # start of the next line
        nxt[:-1] = starts[1:]
        nxt[-1] = c.size
        lens = nxt - starts
        lens[: nl.size] -= 1  # the newline
        if end + _PAD <= a.size:  # fixed-width windows may run into the next block
            cp = a[pos : end + _PAD]
        else:
            cp = np.empty(c.size + _PAD, dtype=np.uint8)
            cp[: c.size] = c
            cp[c.size :] = _SP
        if self.buf.find(b"\r", pos, end) >= 0:  # CRLF line ends: drop the CR too
            cr = np.flatnonzero(cp[starts + np.maximum(lens - 1, 0)] == 13)
            lens[cr[lens[cr] > 0]] -= 1
        g = _rows(cp, starts, 32)
        is_data, pid_all = _data_lines(g, lens)
        first = g[:, 0]

        # The text of all other lines, joined, for the regular expressions.
        ol = np.flatnonzero(~is_data)
        brk = np.flatnonzero(np.diff(ol) != 1) + 1
        r_first = ol[np.concatenate(([0], brk))] if ol.size else ol
        r_last = ol[np.concatenate((brk - 1, [ol.size - 1]))] if ol.size else ol
        b0, b1 = starts[r_first], nxt[r_last]
        mv = memoryview(c)
        text = b"".join([mv[s:e] for s, e in zip(b0.tolist(), b1.tolist(), strict=True)])
        toff = np.concatenate(([0], np.cumsum(b1 - b0)[:-1])) if b0.size else b0

        def block_pos(tpos):
            """Block offsets of positions in ``text``."""
            tpos = np.asarray(tpos, dtype=np.int64)
            r = np.searchsorted(toff, tpos, side="right") - 1
            return b0[r] + tpos - toff[r]

        def lines_of(tpos):
            """Block line indices of positions in ``text``."""
            return np.searchsorted(starts, block_pos(tpos), side="right") - 1

        vec = _hits(_VEC, text, 1)
        hdr_l = lines_of(vec[0])
        ptid_l = lines_of(_hits(_PTID, text))
        tabs = _hits(_EIGTAB, text)
        if tabs.size:
            self.eigtab += zip(
                (pos + block_pos(tabs)).tolist(),
                (self.line0 + lines_of(tabs) + 1).tolist(),
                strict=True,
            )
        # Lines that look like eigenvalue-table rows, each to be found under a table title:
        # the few other lines that start as one does (a blank, then the mode number ending in
        # column 9, blanks and digits to column 19) are matched in full.
        go = g[ol]
        cand = (go[:, 0] == _SP) & _DIGIT[go[:, 8]] & _SPACE_OR_DIGIT[go[:, 1:19]].all(axis=1)
        for i in ol[cand].tolist():
            if _TABLE_ROW.match(bytes(cp[starts[i] : starts[i] + lens[i]])):
                self.table_rows.append(self.line0 + i + 1)
        # Non-blank other lines.
        run_of = np.repeat(np.arange(b0.size), r_last - r_first + 1)
        tstart = toff[run_of] + starts[ol] - b0[run_of] if ol.size else ol
        ta = np.frombuffer(text, dtype=np.uint8)
        nonblank = np.zeros(nlines, dtype=bool)
        if ol.size:
            nonblank[ol] = np.logical_or.reduceat(ta > _SP, tstart)

        base = self.n_headers
        nh = hdr_l.size
        if nh:
            self._headers(pos, text, (lines_of, block_pos), vec, hdr_l, starts, first, is_data)

        other = nonblank.copy()
        other[hdr_l] = False
        other[ptid_l] = False
        data_l = np.flatnonzero(is_data)
        other_l = np.flatnonzero(other)
        g0 = self.line0
        # Owner of a data line: the last header above it (base - 1 is the previous block's
        # last header), unless a line of other text lies between them.
        k = np.cumsum(np.bincount(hdr_l, minlength=nlines))[data_l] - 1  # headers above, - 1
        owner = np.where(k >= 0, base + k, base - 1)
        hl, oln = g0 + hdr_l, g0 + other_l
        h_line = np.where(k >= 0, hl[np.maximum(k, 0)] if hl.size else 0, self.last_header_line)
        j = np.cumsum(other)[data_l] - 1
        o_line = np.where(j >= 0, oln[np.maximum(j, 0)] if oln.size else 0, self.last_other_line)
        owned = (owner >= 0) & (h_line > o_line)
        if nh:
            self.last_header_line = g0 + int(hdr_l[-1])
        if other_l.size:
            self.last_other_line = g0 + int(other_l[-1])
        # Point lines that no header owns, by run: the first line of each, for the check
        # that they belong to another table (:func:`orphan_error`).
        lone = data_l[~owned]
        if lone.size:
            after_data = np.where(lone > 0, is_data[np.maximum(lone - 1, 0)], self.prev_data)
            lone = lone[~after_data]
            self.orphans += zip(
                (pos + starts[lone]).tolist(), (g0 + lone + 1).tolist(), strict=True
            )
        self.prev_data = bool(is_data[-1])
        self.line0 += nlines
        self.n_headers += nh

        od = data_l[owned]
        if od.size == 0:
            return
        own = owner[owned]
        cnt = np.bincount(own - own[0])
        self.counts.append((own[0] + np.arange(cnt.size), cnt))
        lineno = g0 + od + 1
        pid = pid_all[od]
        ptype = g[od, 20]
        bad = (ptype != _G) & (ptype != _S) & (ptype != _E)
        if bad.any():
            i = int(np.argmax(bad))
            raise ReadError(
                f"point {pid[i]}: type expected G, S or E, found {chr(ptype[i])!r}",
                path=self.name,
                line=int(lineno[i]),
            )
        if self.keep is not None:
            sel = np.isin(pid, self.keep)
            sc = ptype != _G
            if sc.any():
                sel[sc] = np.isin(pid[sc, None] + np.arange(6), self.keep).any(axis=1)
            od, own, lineno, pid, ptype = od[sel], own[sel], lineno[sel], pid[sel], ptype[sel]
            if od.size == 0:
                return
        st, ln = starts[od], lens[od]
        long = np.flatnonzero(ln > _LINE_W)
        for i in long.tolist():  # text beyond the R3 field would be a misread line
            tail = bytes(cp[st[i] + _LINE_W : st[i] + ln[i]])
            if tail.strip():
                raise ReadError(
                    f"point {pid[i]}: expected nothing after the R3 field (column "
                    f"{_LINE_W}), found {tail.strip().decode('latin-1')!r}",
                    path=self.name,
                    line=int(lineno[i]),
                )
        w0, w1, width = _fields(cp, st, ln)
        try:
            vals, present = parse_field_words(w0, w1, width)
        except FortranFloatError as e:
            r, comp = divmod(e.index, 6)
            raise ReadError(
                f"point {pid[r]}, column {_COMPONENTS[comp]}: expected a number, found "
                f"{e.text.strip()!r}",
                path=self.name,
                line=int(lineno[r]),
            ) from None
        present = present.reshape(-1, 6)
        sc = ptype != _G
        if sc.any():
            gap = sc & (np.diff(present.view(np.int8), axis=1) > 0).any(axis=1)
            if gap.any():
                i = int(np.argmax(gap))
                raise ReadError(
                    f"scalar/extra point line {pid[i]}: expected values packed from the first "
                    "column (consecutive point ids), found a blank field between values",
                    path=self.name,
                    line=int(lineno[i]),
                )
        self.parts.append((own, pid, ptype, vals.reshape(-1, 6), present, lineno))

    def _headers(self, pos, text, tmap, vec, hdr_l, starts, first, is_data):
        """Record the headers of a block with the subcase and eigenvalue of their pages.

        As :func:`_page_context`, vectorized: walking up from a header over at most
        ``_WINDOW`` lines (within 700 bytes), the nearest ``EIGENVALUE =`` line gives the
        eigenvalue (unless the header line has one before the title), and the walk stops at a
        label line (carriage control ``0``; it gives the subcase), a page-top line (``1``) or a
        data line.  Headers whose lines above lie in the previous block use the function.
        """
        lines_of, block_pos = tmap
        nlines = starts.size
        hp = block_pos(vec[0])
        modes = _ints(vec[1])
        n = hdr_l.size
        texts: dict[bytes, int] = {}  # EIGENVALUE = texts, numbered
        eig_line = np.full(nlines, -1, dtype=np.int64)  # the first of a line, as numbered
        own = np.full(n, -1, dtype=np.int64)  # ... printed on the header line, before the title
        tp, hits = _hits(_EIGVAL, text, 1)
        if hits:
            tid = np.array([texts.setdefault(t, len(texts)) for t in hits], dtype=np.int64)
            bp = block_pos(tp)
            el = np.searchsorted(starts, bp, side="right") - 1
            first_hit = np.concatenate(([True], el[1:] != el[:-1]))
            el, tid, bp = el[first_hit], tid[first_hit], bp[first_hit]
            line_tid = np.full(nlines, -1, dtype=np.int64)
            line_tid[el] = tid
            line_bp = np.full(nlines, np.iinfo(np.int64).max, dtype=np.int64)
            line_bp[el] = bp
            own = np.where(line_bp[hdr_l] < hp, line_tid[hdr_l], -1)
            excl = []
            for word in (b"COMPLEX", b"TRIAL"):
                i = text.find(word)
                while i >= 0:
                    excl.append(i)
                    i = text.find(word, i + 1)
            if excl:
                line_tid[lines_of(excl)] = -1
            eig_line = line_tid
        sub_line = np.full(nlines, _NONE, dtype=np.int64)
        sp, subs = _hits(_SUBCASE_AT, text, 1)
        if subs:
            word = _WORD_CHAR[np.frombuffer(text, dtype=np.uint8)[np.maximum(sp - 1, 0)]]
            word &= sp > 0  # as \b: not the end of another word
            sl = lines_of(sp)
            sub_of = _ints(subs)
            sl, sub_of = sl[~word], sub_of[~word]
            first_on_line = np.concatenate(([True], sl[1:] != sl[:-1]))
            sub_line[sl[first_on_line]] = sub_of[first_on_line]
        idx = np.arange(nlines)
        stop = (first == ord("0")) | (first == ord("1")) | is_data
        last_stop = np.maximum.accumulate(np.where(stop, idx, -1))
        last_eig = np.maximum.accumulate(np.where(eig_line >= 0, idx, -1))
        gpos = pos + starts[hdr_l]
        lo = np.maximum(
            hdr_l - _WINDOW,
            np.searchsorted(starts, np.where(gpos > 700, starts[hdr_l] - 700, -1), side="right"),
        )
        above = np.maximum(hdr_l - 1, 0)
        s1 = np.where(hdr_l > 0, last_stop[above], -1)
        e = np.where((hdr_l > 0) & (own < 0), last_eig[above], -1)
        ev = (e >= lo) & ((s1 < lo) | (e >= s1))
        s = np.where(ev & (e == s1), np.where(e > 0, last_stop[np.maximum(e - 1, 0)], -1), s1)
        sv = s >= lo
        sub = np.where(
            sv & (first[np.maximum(s, 0)] == ord("0")), sub_line[np.maximum(s, 0)], _NONE
        )
        tix = np.where(own >= 0, own, np.where(ev, eig_line[np.maximum(e, 0)], -1))
        lines = self.line0 + hdr_l + 1
        eig = np.full(n, np.nan)
        for i in np.flatnonzero((hdr_l < _WINDOW) & (pos > 0)).tolist():
            sc, et = _page_context(self.buf, pos + int(hp[i]))
            sub[i] = _NONE if sc is None else sc
            tix[i] = -1
            if et is not None:
                eig[i] = self._eigenvalue(et, int(lines[i]) - 1)
        if texts:
            used = tix >= 0
            tv = np.full(len(texts), np.nan)
            names = list(texts)
            for k in sorted(set(tix[used].tolist())):
                at = int(np.argmax(tix == k))
                tv[k] = self._eigenvalue(names[k], int(lines[at]) - 1)
            eig[used] = tv[tix[used]]
        self.hdr.append((pos + hp, lines, modes, sub, eig))
