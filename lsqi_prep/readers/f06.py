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
The file is mapped and scanned in blocks of whole lines (2 MB).  Per block, every line is
classified at once with numpy: a vector data line has a fixed signature in columns 1-26, tested
as 8-byte words, which also give the point id.  The other lines are joined into one short text
in which the regular expressions find the headers, the ``EIGENVALUE =`` and ``SUBCASE`` labels
and the eigenvalue tables; the page context of each header (the walk of :func:`_page_context`)
is computed with arrays over the block's lines.  Each data line is given to the last header
before it unless a line of other text lies between.  The six fields of the data lines are cut
out as two 8-byte words each and converted together (:func:`._fortran.parse_field_words`: the
printed ``E13.6`` form, ``0.0`` and blanks by integer arithmetic, any other form by the general
path), columns past the end of a line taken as blank.  With ``points=`` the lines of other
points are dropped before their fields are cut out, so memory follows what is kept.  The values
stay in the blocks' arrays until they are written into the mode-shape matrix.
"""

from __future__ import annotations

import dataclasses
import io
import mmap
import operator
import os
import re
import threading
import traceback
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..modeset import ModeSet, Provenance, file_sha256
from . import EigenTable, register
from ._fortran import FortranFloatError, parse_field_words, parse_float

__all__ = [
    "F06EigenTable",
    "F06Vector",
    "PointSetError",
    "read",
    "read_as_printed",
    "read_eigenvalues",
    "read_vectors",
]


class PointSetError(ReadError):
    """The modes of a subcase are printed over different points (no one mode set holds them)."""


_VEC = re.compile(rb"R E A L   E I G E N V E C T O R   N O \. *(\d+)")
_CPLX = re.compile(rb"C O M P L E X   E I G E N V E C T O R")
_EIGTAB = re.compile(rb"R E A L   E I G E N V A L U E S")
_PTID = re.compile(rb"POINT ID\.")
_EIGVAL = re.compile(rb"EIGENVALUE = *(\S+)")
_SUBCASE = re.compile(rb"\bSUBCASE +(\d+)")
_ROW = re.compile(rb"^ *(\d+) +(\d+) +(.*?)\s*$")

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


# ---------------------------------------------------------------------------- input handling
class _Input:
    """The bytes of a path (memory-mapped) or of a text buffer, with name and digest."""

    def __init__(self, source, want_sha: bool = True):
        self._map = None
        self._file = None
        self._sha_thread = None
        self._sha = ""
        if isinstance(source, io.TextIOBase):
            self.name = getattr(source, "name", "<stream>")
            self.buf = source.read().encode("latin-1", errors="replace")
            return
        if not isinstance(source, (str, os.PathLike)):
            raise TypeError(f"source: expected a path or a text buffer, found {type(source)}")
        self.name = str(source)
        path = Path(source)
        if not path.is_file():
            raise ReadError("no such file", path=self.name)
        self._file = open(path, "rb")
        size = os.fstat(self._file.fileno()).st_size
        if size == 0:
            self.buf = b""
        else:
            self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
            self.buf = self._map
        if want_sha:
            # hashlib releases the GIL on large buffers: hash on the second core meanwhile.
            self._sha_thread = threading.Thread(target=self._hash, daemon=True)
            self._sha_thread.start()

    def _hash(self):
        import hashlib

        self._sha = (
            hashlib.sha256(self.buf).hexdigest()
            if self._map is not None
            else (file_sha256(self.name))
        )

    @property
    def sha256(self) -> str:
        if self._sha_thread is not None:
            self._sha_thread.join()
            self._sha_thread = None
        return self._sha

    def close(self):
        if self._sha_thread is not None:
            self._sha_thread.join()
        self.buf = b""
        if self._map is not None:
            try:
                self._map.close()
            except BufferError:
                pass  # a view is still alive somewhere: the map closes when it goes
            self._map = None
        if self._file is not None:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if tb is not None:
            # The frames of an error hold array views of the map: drop their locals so that
            # the map can be closed and the error, not a BufferError, reaches the caller.
            traceback.clear_frames(tb)
        self.close()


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


def _looks_like_data(line: bytes) -> bool:
    return (
        len(line) > _FIRST_FIELD
        and line[:1] == b" "
        and line[1:14].strip().isdigit()
        and line[14:20] == b"      "
        and line[20:21].isupper()
    )


# ---------------------------------------------------------------------------- eigenvalues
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
    with _Input(source, want_sha=False) as inp:
        return [_to_eigentable(t) for t in _parse_tables(inp.buf, inp.name)]


# ---------------------------------------------------------------------------- eigenvectors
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
_SUBCASE_AT = re.compile(rb"SUBCASE +(\d+)")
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
        self.n_headers = 0
        self.last_header_line = -1  # global 0-based line of the last header seen
        self.last_other_line = -1  # ... of the last line of other text
        self.line0 = 0
        self.eig_cache: dict = {}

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


def _normalization(gm, shapes) -> str:
    """'mass' when every generalized mass prints as 1; 'max' when they differ from 1, or,
    without a table, when every vector's largest magnitude prints as 1 (NORM=MAX)."""
    if gm is not None:
        return "mass" if np.all(np.abs(gm - 1.0) <= 1e-4) else "max"
    if shapes.size and np.all(np.abs(np.abs(shapes).max(axis=0) - 1.0) <= 1e-6):
        return "max"
    return "unknown"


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
    return read_contents(source, points=points)[0]


def read_contents(source, *, points=None) -> tuple[list[ModeSet], list[F06EigenTable]]:
    """:func:`read` and :func:`read_eigenvalues` in one pass over the file."""
    with _Input(source) as inp:
        scan, rows = _scan_vectors(inp, points)
        tables = _parse_tables(
            inp.buf,
            inp.name,
            scan.eigtab,
            scan.h_pos,
            [None if x == _NONE else int(x) for x in scan.h_sub.tolist()],
        )
        prov = Provenance(inp.name, inp.sha256, "f06")
    return _assemble(rows, tables, prov.path, prov), [_to_eigentable(t) for t in tables]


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
    with _Input(source, want_sha=False) as inp:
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


def _scan_vectors(inp: _Input, points) -> tuple[_Scan, _Rows]:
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
    read_contents=read_contents,
    sniff=_sniff,
    description="Nastran printed output (real eigenvalues and eigenvectors)",
)
