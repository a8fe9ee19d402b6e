"""Vectorized parsing of numbers as Fortran prints them.

Nastran writes reals with Fortran edit descriptors, which yield forms Python's ``float`` does not
accept: an exponent without its letter when it needs three digits (``1.234567-100``), a ``D``
exponent (``1.0D+00``), or, in input decks, a shorthand exponent (``2.9+7``, ``-3.6-05``).  The
functions here accept all of those plus every form ``float`` accepts, and convert whole arrays
of fields at once.

The fast path recognises the layout Nastran uses for printed output, ``[ -]d.ddddddE[+-]dd``
right-aligned in its field, and computes the value from the digit codes with integer arithmetic;
the result is the correctly rounded double, identical to ``float(text)``.  Every other field goes
through a general path (exponent letter repaired, then numpy's string conversion).

Public API (kept stable; other readers import it)
-------------------------------------------------
``parse_float(text) -> float``
``parse_floats(fields) -> ndarray[float64]``
``parse_char_matrix(chars) -> ndarray[float64]``
``parse_field_words(w0, w1) -> (ndarray[float64], ndarray[bool])`` (printed 15-column fields)
``parse_e18_words(lead, w0, w1) -> (ndarray[float64], ndarray[bool])`` (punched 18-column
fields, fast path only)
``FortranFloatError`` (:mod:`lsqi_prep.errors`; ``index`` and ``text`` of the first bad field)
"""

from __future__ import annotations

import functools
import re

import numpy as np

from ..errors import FortranFloatError

__all__ = [
    "FortranFloatError",
    "parse_char_matrix",
    "parse_e18_words",
    "parse_field_words",
    "parse_float",
    "parse_floats",
]

_SP, _PLUS, _MINUS, _DOT = (ord(c) for c in " +-.")
_E, _e, _D, _d = (ord(c) for c in "EeDd")
_0 = ord("0")

# Mantissa digit columns of the canonical 13-character field "-d.ddddddE+dd", from its start.
_MANT_COLS = np.array([1, 3, 4, 5, 6, 7, 8])
_MANT_W = 10.0 ** np.arange(6, -1, -1)
# Powers of ten exactly representable as doubles; beyond them the general path is taken.
_POW10 = 10.0 ** np.arange(23)

_SCALAR = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+))(?:[EeDd]?([+-]\d+)|[EeDd](\d+))?\s*$")


def parse_float(text: str | bytes) -> float:
    """One Fortran-printed real.

    Parameters
    ----------
    text : str or bytes
        E.g. ``"1.5E+03"``, ``"1.234567-100"``, ``"-3.6-05"``, ``"1.0D+00"``, ``" 12 "``.

    Raises
    ------
    FortranFloatError
        When ``text`` is not a number (``index`` is 0).
    """
    s = text.decode("latin-1") if isinstance(text, bytes) else str(text)
    m = _SCALAR.match(s)
    if m is None:
        try:
            return float(s)  # nan, inf and other forms float itself accepts
        except ValueError:
            raise FortranFloatError(0, s) from None
    mant, exp1, exp2 = m.groups()
    exp = exp1 if exp1 is not None else exp2
    return float(mant if exp is None else f"{mant}e{exp}")


def parse_floats(fields) -> np.ndarray:
    """Fortran-printed reals, converted all at once.

    Parameters
    ----------
    fields : array_like of str or bytes, any shape
        One number per element; leading and trailing blanks are ignored.

    Returns
    -------
    values : float64 ndarray, the shape of ``fields``

    Raises
    ------
    FortranFloatError
        Naming the flat index and text of the first field that is not a number (a blank field
        is not a number).
    """
    a = np.asarray(fields)
    shape = a.shape
    if a.dtype.kind == "U":
        try:
            a = np.char.encode(a, "ascii")
        except UnicodeEncodeError:
            flat = a.reshape(-1)
            for i, t in enumerate(flat.tolist()):
                if not t.isascii():
                    raise FortranFloatError(i, t) from None
    elif a.dtype.kind != "S":
        a = a.astype("S")
    a = np.ascontiguousarray(a.reshape(-1))
    if a.size == 0:
        return np.empty(shape, dtype=np.float64)
    w = a.dtype.itemsize
    chars = a.view(np.uint8).reshape(-1, w)
    # Trailing NULs are how numpy pads short bytes; they are blanks here.
    chars = np.where(chars == 0, np.uint8(_SP), chars)
    return parse_char_matrix(chars).reshape(shape)


def parse_char_matrix(chars: np.ndarray, *, at: int | None = None) -> np.ndarray:
    """Reals from a matrix of character codes, one field per row.

    Parameters
    ----------
    chars : (n, w) uint8
        ASCII codes of ``n`` fields of width ``w`` (blank padded on either side).
    at : int, optional
        Column where a 13-character ``[ -]d.ddddddE[+-]dd`` field starts when the layout is
        the printed one (the other columns blank); default ``w - 13`` (right-aligned).  Only
        the speed depends on it: any other layout is parsed all the same.

    Returns
    -------
    values : (n,) float64

    Raises
    ------
    FortranFloatError
        Naming the row and text of the first field that is not a number.
    """
    chars = np.asarray(chars, dtype=np.uint8)
    n, w = chars.shape
    out = np.empty(n, dtype=np.float64)
    if n == 0:
        return out
    at = w - 13 if at is None else int(at)
    if 0 <= at <= w - 13:
        ok, vals = _canonical(chars[:, at : at + 13])
        if at > 0:
            ok &= np.all(chars[:, :at] == _SP, axis=1)
        if at + 13 < w:
            ok &= np.all(chars[:, at + 13 :] == _SP, axis=1)
        out[ok] = vals[ok]
        rest = np.flatnonzero(~ok)
    else:
        rest = np.arange(n)
    if rest.size:
        sub = chars[rest]
        zero = _is_zero(sub)  # Nastran prints exact zeros as "0.0"
        out[rest[zero]] = 0.0
        if not zero.all():
            rest = rest[~zero]
            out[rest] = _general(sub[~zero], rest)
    return out


def _is_zero(c: np.ndarray) -> np.ndarray:
    """Rows that read ``0.0`` with blanks around it (anywhere in the field)."""
    nonblank = c != _SP
    count = nonblank.sum(axis=1)
    first = np.argmax(nonblank, axis=1)
    rows = np.arange(c.shape[0])
    w = c.shape[1]
    ok = (count == 3) & (first <= w - 3)
    f = np.minimum(first, w - 3)
    return ok & (c[rows, f] == _0) & (c[rows, f + 1] == _DOT) & (c[rows, f + 2] == _0)


def _canonical(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of fields laid out exactly as ``[ -]d.ddddddE[+-]dd`` and where that holds.

    ``c`` is (n, 13) uint8.  The mantissa is an exact integer below 1e7 (a float64 dot product
    of digits is exact) and the power of ten is exact, so one multiplication or division gives
    the correctly rounded result.
    """
    d = c - np.uint8(_0)  # wraps below '0', so "is a digit" is d <= 9
    dm = d[:, _MANT_COLS]
    s0, s1 = c[:, 0], c[:, 10]
    ok = (dm <= 9).all(axis=1)
    ok &= (d[:, 11] <= 9) & (d[:, 12] <= 9)
    ok &= (c[:, 2] == _DOT) & (c[:, 9] == _E)
    ok &= (s0 == _SP) | (s0 == _MINUS)
    ok &= (s1 == _PLUS) | (s1 == _MINUS)
    mant = dm.astype(np.float64) @ _MANT_W
    exp = d[:, 11].astype(np.int16) * 10 + d[:, 12]
    exp = np.where(s1 == _MINUS, -exp, exp) - 6
    ok &= np.abs(exp) <= 22
    p = _POW10[np.minimum(np.abs(exp), 22)]
    vals = np.where(exp >= 0, mant * p, mant / p)
    np.negative(vals, out=vals, where=s0 == _MINUS)
    return ok, vals


def _general(chars: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Any real form: repair a missing or ``D`` exponent letter, then convert."""
    c = chars.copy()
    c[(c == _D) | (c == _d)] = _E
    k, w = c.shape
    has_e = np.any((c == _E) | (c == _e), axis=1)
    isdig = (c >= _0) & (c <= _0 + 9)
    sign = (c == _PLUS) | (c == _MINUS)
    # An exponent sign follows a digit or the decimal point.
    exp_sign = np.zeros_like(sign)
    exp_sign[:, 1:] = sign[:, 1:] & (isdig[:, :-1] | (c[:, :-1] == _DOT))
    need = exp_sign.any(axis=1) & ~has_e
    fixed = np.full((k, w + 1), _SP, dtype=np.uint8)
    fixed[:, :w] = c
    if need.any():
        pos = np.where(need, np.argmax(exp_sign, axis=1), w)
        col = np.arange(w + 1)
        src = np.clip(np.where(col[None, :] > pos[:, None], col - 1, col), 0, w - 1)
        shifted = np.take_along_axis(c, src, axis=1)
        shifted[col[None, :] == pos[:, None]] = _E
        fixed[need] = shifted[need]
    strs = fixed.view(f"S{w + 1}").reshape(-1)
    try:
        return strs.astype(np.float64)
    except ValueError:
        pass
    vals = np.empty(k, dtype=np.float64)
    for i, s in enumerate(strs.tolist()):
        try:
            vals[i] = float(s)
        except ValueError:
            raise FortranFloatError(
                int(rows[i]), chars[i].tobytes().decode("latin-1").strip()
            ) from None
    return vals


# ---------------------------------------------------------------------------- 15-column fields
def _word(text: bytes) -> np.uint64:
    """The little-endian 8-byte word of ``text`` (first character in the lowest byte)."""
    return np.uint64(int.from_bytes(text, "little"))


# A field's 16 bytes as two words: word 0 holds columns 1-8 ("s" "d" "." "d" "d" "d" "d" "d"),
# word 1 columns 9-16 ("d" "E" "s" "d" "d" " " " " and the next field's first column).  After
# an xor with _XOR, digits read 0-9, fixed characters 0 and the exponent sign 0 ("+") or 6
# ("-"); a byte b passes when neither b nor b + _ADD (0x76 for digits, 0x7F for fixed
# characters, 0x79 for the exponent sign) reaches 0x80.  A carry out of a byte only comes from
# one that fails already, so it cannot make a neighbour pass.  The exponent sign codes 1-5
# that pass this test (the characters "*()/.") and any mantissa sign other than " " or "-"
# are refused by the lookup tables below.
_XOR0 = _word(b"\x00" + b"0" + b"." + b"0" * 5)
_XOR1 = _word(b"0" + b"E" + b"+" + b"00" + b"  " + b"\x00")
_ADD0 = _word(b"\x00\x76\x7f\x76\x76\x76\x76\x76")
_ADD1 = _word(b"\x76\x7f\x79\x76\x76\x7f\x7f\x00")
_HI0 = _word(b"\x00\x80\x80\x80\x80\x80\x80\x80")
_HI1 = _word(b"\x80\x80\x80\x80\x80\x80\x80\x00")
_LOW7 = _word(b"\xff" * 7 + b"\x00")  # the 15 columns of a field end in byte 7 of word 1
_SP8 = _word(b" " * 8)
_SP7 = _SP8 & _LOW7
_ZERO0 = _word(b" 0.0    ")
_U4, _U8, _U16, _U24, _U32, _U56 = (np.uint64(k) for k in (4, 8, 16, 24, 32, 56))
_BYTE, _BYTE1 = np.uint64(0xFF), np.uint64(0xFF00)
_DIGITS8 = (  # 8 digit values to an integer: pairs, quadruples, octets (multiply and shift)
    (np.uint64(0x00FF00FF00FF00FF), np.uint64(100 * 65536 + 1), _U16),
    (np.uint64(0x0000FFFF0000FFFF), np.uint64(10000 * 2**32 + 1), _U32),
)
# The value is the 7-digit mantissa times 10**(+-e - 6) for exponent digits e (at most 16):
# one multiplication and one division by exactly representable powers of ten, so a single
# rounding.  Indexed by the two digit values d1 | d2 << 8 and the exponent sign code << 12
# (0 "+", 6 "-"); 0.0 in _EXP_MUL marks the exponents left to the general path.
_EXP_MUL = np.zeros(1 << 15)
_EXP_DIV = np.ones(1 << 15)
for _e in range(17):
    _k = (_e // 10) | (_e % 10) << 8
    _EXP_MUL[_k] = _POW10[max(_e - 6, 0)]
    _EXP_DIV[_k] = _POW10[max(6 - _e, 0)]
    _EXP_MUL[_k | 6 << 12] = 1.0
    _EXP_DIV[_k | 6 << 12] = _POW10[_e + 6]
_EXP_DIGITS, _EXP_SIGN = np.uint64(0x0F0F), np.uint64(7 << 12)
# The mantissa sign character to a factor: " " 1, "-" -1, anything else 0 (refused).
_SIGN = np.zeros(256)
_SIGN[_SP], _SIGN[_MINUS] = 1.0, -1.0
_CHUNK = 16384  # fields per pass: the temporaries stay in cache


@functools.lru_cache(maxsize=8)
def _blanking(k: int) -> tuple[np.ndarray, ...]:
    """Masks that blank the columns of ``k`` side-by-side fields past a row's text.

    Row ``r`` of each (15 k + 1, k) table is for a row with ``r`` columns of text from the
    first field on: ``keep0``/``keep1`` keep the columns of word 0/1 of each field that lie
    within them, ``fill0``/``fill1`` hold blanks where the others were.
    """
    w = np.clip(np.arange(15 * k + 1)[:, None] - 15 * np.arange(k), 0, 15)
    out = []
    for cols in (np.minimum(np.arange(16), 8), np.maximum(np.arange(16) - 8, 0)):
        keep = np.array([int.from_bytes(b"\xff" * c, "little") for c in cols], np.uint64)[w]
        out += [keep, ~keep & _SP8]
    return tuple(out)


def _field_chunk(w0, w1, vals, ok):
    """The canonical fields of one chunk: ``vals`` where ``ok`` (both written in place).

    ``w0`` and ``w1`` are read once each (they may be strided views of the text).
    """
    t0 = w0 ^ _XOR0  # the mantissa sign byte is unchanged by the xor
    t1 = w1 ^ _XOR1
    a = t0 + _ADD0
    a |= t0
    a &= _HI0
    b = t1 + _ADD1
    b |= t1
    b &= _HI1
    a |= b
    np.equal(a, 0, out=ok)
    # Index of the exponent: its two digit values (bytes 3-4 of t1) and its sign code (the
    # low 3 bits of byte 2) as a 15-bit number.
    np.right_shift(t1, _U24, out=b)
    b &= _EXP_DIGITS
    np.right_shift(t1, _U4, out=a)
    a &= _EXP_SIGN
    b |= a
    # Mantissa digits (columns 2, 4-9) into one word, a zero digit first.
    np.right_shift(t0, _U24, out=a)
    a <<= _U16
    a |= t0 & _BYTE1
    t1 <<= _U56
    a |= t1
    a *= np.uint64(10 * 256 + 1)
    a >>= _U8
    for mask, mul, shift in _DIGITS8:
        a &= mask
        a *= mul
        a >>= shift
    np.copyto(vals, a, casting="unsafe")
    idx = b.view(np.intp)
    f = np.take(_EXP_MUL, idx, out=t1.view(np.float64), mode="wrap")
    np.bitwise_and(t0, _BYTE, out=a)  # the mantissa sign character
    f *= np.take(_SIGN, a.view(np.intp), out=t0.view(np.float64), mode="wrap")
    ok &= f != 0.0  # exponents beyond the table, signs other than " " and "-"
    vals *= f  # exact: a power of ten up to 1e10 with its sign, or -1 or 1
    np.take(_EXP_DIV, idx, out=f, mode="wrap")
    vals /= f


def parse_field_words(w0: np.ndarray, w1: np.ndarray, row_width=None) -> tuple:
    """Reals of 15-column printed fields given as two little-endian 8-byte words each.

    This is the layout of Nastran's printed (f06) tables: each field is ``[ -]d.ddddddE[+-]dd``
    starting in its first column with two blanks after it, exactly ``0.0`` for an exact zero,
    or blank.  Fields of the first form with an exponent of at most 16 in magnitude are
    converted with integer arithmetic on the words (the correctly rounded double, as ``float``
    gives); any other field is handed to :func:`parse_char_matrix`.

    Parameters
    ----------
    w0, w1 : uint64 arrays of one shape (n,) or (n, k)
        Columns 1-8 and 9-16 of each field, the first column in the lowest byte (e.g.
        ``'<u8'`` views, possibly strided and unaligned, of the text).  The top byte of ``w1``
        (column 16, the next field's first) is ignored.
    row_width : (n,) int array, optional
        For (n, k) fields lying side by side in rows, 15 columns apart: how many columns of
        each row, from the first field's first column, hold text (a line may end inside or
        before a field); the columns after them are taken as blank.  Default: all.

    Returns
    -------
    values : float64 ndarray, the shape of ``w0``
        0.0 where the field is blank.
    present : bool ndarray, the shape of ``w0``
        False where all 15 columns are blank.

    Raises
    ------
    FortranFloatError
        Naming the flat (C-order) index and text of the first non-blank field that is not a
        number.
    """
    w0 = np.asarray(w0, dtype=np.uint64)
    w1 = np.asarray(w1, dtype=np.uint64)
    shape = w0.shape
    if w0.ndim != 2:
        w0, w1 = w0.reshape(-1, 1), w1.reshape(-1, 1)
    n, k = w0.shape
    if row_width is not None:
        row_width = np.asarray(row_width).reshape(n)
    vals = np.empty((n, k), dtype=np.float64)
    present = np.ones((n, k), dtype=bool)
    ok = np.empty((n, k), dtype=bool)
    general = []  # (flat indices, (m, 2) words) of the fields for the general path
    step = max(1, _CHUNK // max(k, 1))
    for i in range(0, n, step):
        j = min(i + step, n)
        c0 = np.array(w0[i:j], order="C")  # aligned copies: arithmetic on them is faster
        c1 = np.array(w1[i:j], order="C")
        if row_width is not None:
            rw = row_width[i:j]
            k0 = max(int(rw.min(initial=15 * k)) // 15, 0)  # the first field a row ends in
            if k0 < k:  # blank the columns past the text, in that field and the ones after
                r = np.clip(rw, 0, 15 * k)  # a row may end before its first field
                keep0, fill0, keep1, fill1 = (t[:, k0:] for t in _blanking(k))
                for c, keep, fill in ((c0, keep0, fill0), (c1, keep1, fill1)):
                    part = c[:, k0:]
                    part &= keep[r]
                    part |= fill[r]
        _field_chunk(c0, c1, vals[i:j], ok[i:j])
        rest = np.flatnonzero(~ok[i:j])
        if not rest.size:
            continue
        r0, r1 = c0.reshape(-1)[rest], c1.reshape(-1)[rest] & _LOW7
        blank = (r0 == _SP8) & (r1 == _SP7)
        zero = (r0 == _ZERO0) & (r1 == _SP7)
        flat = rest + i * k
        present.reshape(-1)[flat[blank]] = False
        vals.reshape(-1)[flat[blank | zero]] = 0.0
        other = ~(blank | zero)
        if other.any():
            general.append((flat[other], np.stack((r0[other], r1[other]), axis=1)))
    vals, present = vals.reshape(-1), present.reshape(-1)
    if general:
        rest = np.concatenate([g[0] for g in general])
        words = np.concatenate([g[1] for g in general]).astype("<u8")
        chars = words.view(np.uint8).reshape(-1, 16)[:, :15]
        try:
            vals[rest] = parse_char_matrix(chars, at=0)
        except FortranFloatError as err:
            raise FortranFloatError(int(rest[err.index]), err.text) from None
    return vals.reshape(shape), present.reshape(shape)


# ---------------------------------------------------------------------------- 18-column fields
_LOW5 = _word(b"\xff" * 5 + b"\0" * 3)
_SP5 = _word(b" " * 5 + b"\0" * 3)
_SP56 = _word(b"\0" * 5 + b"  \0")


def parse_e18_words(lead: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> tuple:
    """Reals of 18-column punched fields (``1P,E18.6``) in the canonical layout, and where.

    The layout is five blanks, then ``[ -]d.ddddddE[+-]dd`` in columns 6-18.  Fields of that
    layout with an exponent of at most 16 in magnitude are converted with integer arithmetic
    on the words (the correctly rounded double, as ``float`` gives); for every other field
    ``ok`` is False and its value undefined: the caller parses those (blank fields, other
    forms, non-numbers) by the general path, e.g. :func:`parse_char_matrix`.

    Parameters
    ----------
    lead, w0, w1 : uint64 arrays of one shape
        Columns 1-8, 6-13 and 14-21 of each field, the first column in the lowest byte (e.g.
        gathered from ``'<u8'`` views of the text).  Only columns 1-5 of ``lead`` are looked
        at, and columns 19-21 of ``w1`` (beyond the field) are ignored.

    Returns
    -------
    values : float64 ndarray, the shape of ``w0``
    ok : bool ndarray, the shape of ``w0``
    """
    lead = np.asarray(lead, dtype=np.uint64)
    shape = lead.shape
    lead = lead.reshape(-1)
    w0 = np.asarray(w0, dtype=np.uint64).reshape(-1)
    w1 = np.asarray(w1, dtype=np.uint64).reshape(-1)
    n = lead.size
    vals = np.empty(n, dtype=np.float64)
    ok = np.empty(n, dtype=bool)
    for i in range(0, n, _CHUNK):
        j = min(i + _CHUNK, n)
        c0 = np.array(w0[i:j], order="C")
        c1 = w1[i:j] & _LOW5  # the columns past the field read as the two blanks expected
        c1 |= _SP56
        _field_chunk(c0, c1, vals[i:j], ok[i:j])
        c0 = np.bitwise_and(lead[i:j], _LOW5, out=c0)
        ok[i:j] &= c0 == _SP5
    return vals.reshape(shape), ok.reshape(shape)
