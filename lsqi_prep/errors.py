"""The error hierarchy.

Every error the library raises on bad input derives from :class:`LsqiError` and from the
built-in exception it refines, so callers may catch either.  Messages name the file, the line
or field, what was expected and what was found.  The CLI maps them to exit codes.
"""

from __future__ import annotations

from collections.abc import Iterable


def listed(values: Iterable, limit: int = 8) -> str:
    """``"1, 2, 3 (and 7 more)"``: at most ``limit`` values of a list for a message."""
    values = [v.item() if hasattr(v, "item") else v for v in values]
    more = f" (and {len(values) - limit} more)" if len(values) > limit else ""
    return ", ".join(str(v) for v in values[:limit]) + more


def shown(text: str, limit: int = 80) -> str:
    """``text`` quoted for a message, cut after ``limit`` characters (a damaged file can hold
    a line of megabytes): ``"'GRID    1 ...' (200000 characters)"``."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


class LsqiError(Exception):
    """Base class of all lsqi-prep errors."""

    exit_code = 2


class ReadError(LsqiError, ValueError):
    """An input file cannot be read: names the file, the line and what was expected."""

    def __init__(self, message: str, *, path=None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = self.path + (f", line {line}" if line is not None else "") + ": "
        elif line is not None:
            where = f"line {line}: "
        super().__init__(where + message)


class PointSetError(ReadError):
    """The modes of a subcase are printed over different points (no one mode set holds them)."""


class BucklingError(ReadError):
    """The file holds buckling eigenvectors: their eigenvalues are load factors, not omega**2,
    so they are no mode set for elastic model transitions."""


class FortranFloatError(LsqiError, ValueError):
    """A field is not a number (the vectorized field parsers of ``readers._fortran``).

    Readers turn it into a :class:`ReadError` naming the file, line and column.

    Attributes
    ----------
    index : int
        Flat (C-order) index of the first offending field.
    text : str
        That field's text, blanks stripped.
    """

    def __init__(self, index: int, text: str):
        self.index = int(index)
        self.text = text
        super().__init__(f"expected a number, found {text!r}")


class ManifestError(ReadError):
    """A manifest or configuration file is invalid (unknown key, wrong type, ...)."""


class SelectionError(LsqiError, ValueError):
    """A requested subcase, mode, point or DOF does not exist in the data."""


class TableError(LsqiError, ValueError):
    """A lookup table is invalid, of an unsupported version, or corrupted."""


class OutputError(LsqiError, OSError):
    """An output file cannot be written: no space left, no permission, or another process is
    writing it.  Names the requested path (never the temporary file)."""


class NumericalError(LsqiError, ArithmeticError):
    """A numerical precondition failed (rank deficiency, non-finite data)."""


class FactorArgumentError(LsqiError, ValueError):
    """An argument of the numerical core has the wrong shape, type or domain."""


class RecordError(LsqiError, ValueError):
    """The arrays given for a record (ModeSet, Geometry, Frame) break its invariants: rows and
    columns that do not match, ids out of order, undefined frames."""
