"""Ids as users write them: point ids (explicit, inclusive ranges, files) and dispersion ids.

One rule everywhere (manifest ``gridpoints``, ``pick --ids-file``, ``--exclude``/``--force``,
the files ``pick -o`` writes): a point id is a positive integer.  Ranges stay ranges: an
:class:`IdSet` is intersected with the points that exist, never expanded, so
``[[1, 100000000]]`` costs no more than ``[[101, 155]]``.

Id file format: ids separated by whitespace, commas or newlines; ``#`` starts a comment.

A dispersion id (a manifest's ``dispersions:``) is an integer or a name; given as text (a
quoted YAML string, a line of an id file, an argument), it is the integer exactly when the
text is canonical decimal (``-?(0|[1-9][0-9]*)``): ``"7"`` and ``"-1"`` are 7 and -1,
``"007"`` stays the name ``"007"`` (so ``d{dispersion}`` finds ``d007``).  One function,
:func:`dispersion_id`, applies it wherever an id is read.
"""

from __future__ import annotations

import dataclasses
import io
import numbers
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from .atomic import atomic_text
from .errors import ManifestError, ReadError, SelectionError, shown
from .textio import read_text

#: Largest id count worth handing a reader as an explicit filter (beyond it, read all points
#: and intersect afterwards).
MAX_FILTER_IDS = 1_000_000

_TOKEN = re.compile(r"[\s,]+")

#: Most ids a dispersed set may hold (a range, an ids list or an id file).
MAX_DISPERSIONS = 1_000_000
_DISPERSION_NAME = re.compile(r"[A-Za-z0-9_.-]+")
_DECIMAL = re.compile(r"-?(?:0|[1-9][0-9]*)")


@dataclasses.dataclass(frozen=True)
class IdSet:
    """Point ids given as a list and/or inclusive ranges.

    Attributes
    ----------
    ids : tuple of int
        In the order given, distinct.
    ranges : tuple of (int, int)
        Inclusive ``(first, last)`` pairs, ``1 <= first <= last``.
    """

    ids: tuple = ()
    ranges: tuple = ()

    def __bool__(self) -> bool:
        return bool(self.ids or self.ranges)

    def __or__(self, other: IdSet) -> IdSet:
        return IdSet(tuple(dict.fromkeys(self.ids + other.ids)), self.ranges + other.ranges)

    @property
    def size(self) -> int:
        """Ids listed, counting every id of every range (ranges may overlap the list)."""
        return len(self.ids) + sum(b - a + 1 for a, b in self.ranges)

    def mask(self, point_ids) -> np.ndarray:
        """(n,) bool: which of ``point_ids`` the set holds."""
        p = np.asarray(point_ids, dtype=np.int64).reshape(-1)
        m = np.isin(p, np.asarray(self.ids, dtype=np.int64))
        for a, b in self.ranges:
            m |= (p >= a) & (p <= b)
        return m

    def select(self, point_ids) -> np.ndarray:
        """The ids of ``point_ids`` in the set: (m,) int64, sorted, distinct."""
        p = np.unique(np.asarray(point_ids, dtype=np.int64))
        return p[self.mask(p)]

    def listed(self) -> list[int]:
        """The explicit ids, then each range's ids in order (distinct, first occurrence kept).

        Only for sets whose :attr:`size` is bounded by the caller (e.g. a reader filter).
        """
        out = list(self.ids)
        for a, b in self.ranges:
            out.extend(range(a, b + 1))
        return list(dict.fromkeys(out))

    def reader_filter(self) -> list[int] | None:
        """The ids as a reader's ``points=`` filter, or None (read every point) when the set
        is too large to list; the caller then intersects with :meth:`select`."""
        return self.listed() if self.size <= MAX_FILTER_IDS else None

    def in_order(self, point_ids) -> list[int]:
        """The set's ids that are in ``point_ids``: listed ids first in their order, then
        the range ids present, ascending (how explicit gridpoints are taken)."""
        have = set(np.asarray(point_ids, dtype=np.int64).reshape(-1).tolist())
        first = [i for i in self.ids if i in have]
        rest = IdSet((), self.ranges).select(list(have)).tolist()
        return list(dict.fromkeys(first + rest))


def check_ids(values: Iterable, what: str) -> tuple[int, ...]:
    """``values`` as a tuple of positive integer point ids; SelectionError naming ``what``."""
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise SelectionError(f"{what}: expected positive integer point ids, found {v!r}")
        out.append(int(v))
    return tuple(out)


def dispersion_id(value) -> int | str:
    """``value`` as a dispersion id: an integer, or a name (see the module docstring).

    Parameters
    ----------
    value : int or str
        An integer is kept; text is the integer exactly when it is canonical decimal
        (``"12"``, ``"-1"``, ``"0"``), else a name of letters, digits, ``_``, ``-``, ``.``
        (``"007"``, ``"mc0012"``, ``"+3"`` is refused).

    Raises
    ------
    SelectionError
        ``value`` is neither (a bool, a float, a name with other characters).
    """
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, str) and _DISPERSION_NAME.fullmatch(value):
        return int(value) if _DECIMAL.fullmatch(value) else value
    raise SelectionError(
        "expected a dispersion id (an integer, or a name of letters, digits, '_', '-' and "
        f"'.'), found {shown(value) if isinstance(value, str) else repr(value)}"
    )


def parse_id_list(text: str) -> IdSet:
    """``"101,105,110-120"`` (the command-line form) as an IdSet.

    Raises
    ------
    SelectionError
        Naming the token that is not an id or a range ``first-last`` of positive ids.
    """
    ids, ranges = [], []
    for tok in str(text).replace(" ", "").split(","):
        a, dash, b = tok.partition("-")
        if not (re.fullmatch(r"\d+", a) and (not dash or re.fullmatch(r"\d+", b))):
            raise SelectionError(f"expected ids like 101,105,110-120, found {tok!r}")
        lo, hi = int(a), int(b) if dash else int(a)
        if lo < 1 or hi < lo:
            raise SelectionError(f"expected positive ids and ranges first-last, found {tok!r}")
        if dash:
            ranges.append((lo, hi))
        else:
            ids.append(lo)
    return IdSet(tuple(dict.fromkeys(ids)), tuple(ranges))


def read_id_file(path: str | Path) -> tuple[int, ...]:
    """Point ids from an id file, in file order (repeats kept out).

    Raises
    ------
    ReadError
        Naming the file and line of a token that is not a positive integer, an unreadable
        file, or a file with no ids.
    """
    path = Path(path)
    text = read_text(path, "id file")
    out: list[int] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        for tok in _TOKEN.split(line.split("#", 1)[0].strip()):
            if not tok:
                continue
            if not re.fullmatch(r"\+?\d+", tok) or int(tok) < 1:
                raise ReadError(
                    f"expected a point id (positive integer), found {tok!r}", path=path, line=lineno
                )
            out.append(int(tok))
    if not out:
        raise ReadError("expected point ids, found none", path=path)
    return tuple(dict.fromkeys(out))


def read_dispersion_ids(path: str | Path) -> tuple[int | str, ...]:
    """Dispersion ids from a file of one id a line (``#`` starts a comment), in file order.

    Each line is read by :func:`dispersion_id`; repeats are kept (the manifest names them).

    Raises
    ------
    ManifestError
        Naming the file and line of a word that is not a dispersion id, an unreadable file,
        or more than :data:`MAX_DISPERSIONS` ids (with their count).
    """
    path = Path(path)
    text = read_text(path, "dispersion id file", ManifestError)
    out: list[int | str] = []
    for lineno, line in enumerate(io.StringIO(text), start=1):
        word = line.split("#", 1)[0].strip()
        if not word:
            continue
        if len(out) == MAX_DISPERSIONS:
            more = sum(1 for rest in io.StringIO(text) if rest.split("#", 1)[0].strip())
            raise ManifestError(
                f"{more} dispersion ids, more than a set may hold ({MAX_DISPERSIONS}); "
                "the first one over is on this line",
                path=path,
                line=lineno,
            )
        try:
            out.append(dispersion_id(word))
        except SelectionError as e:
            raise ManifestError(f"one id a line: {e}", path=path, line=lineno) from None
    return tuple(out)


def write_id_file(target, point_ids: Sequence[int], header: Sequence[str] = ()) -> None:
    """Write ids one per line after ``#`` comment lines, atomically (the id file format).

    ``target`` is a path or an open text stream (e.g. ``sys.stdout``).
    """
    if hasattr(target, "write"):
        _write_ids(target, point_ids, header)
        return
    with atomic_text(target) as f:
        _write_ids(f, point_ids, header)


def _write_ids(f, point_ids, header) -> None:
    for h in header:
        f.write(f"# {h}\n")
    for pid in point_ids:
        f.write(f"{int(pid)}\n")
