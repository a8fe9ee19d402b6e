"""Checks on a built lookup table: schema, checksums, version and the stored factors.

:func:`lsqi_prep.table.validate_table` does the checking, with the factor identities held to
the configured thresholds (MATH.md section 5); each of its findings becomes a check finding
under one of four codes.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import TableError
from ..table import validate_table
from .config import CheckConfig
from .findings import Collector

__all__ = ["HDF5_SIGNATURE", "TABLE_CODES", "check_table", "is_table_file"]

#: The first eight bytes of every HDF5 file (at offset 0 for files lsqi-prep writes).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
TABLE_CODES = ("TB001-invalid", "TB002-factors", "TB003-version", "TB004-unreadable")


def is_table_file(path: str | Path) -> bool:
    """Whether ``path`` is meant as a table: an ``.h5``/``.hdf5`` name or the HDF5 signature."""
    p = Path(path)
    if p.suffix.lower() in (".h5", ".hdf5", ".hdf"):
        return True
    try:
        with open(p, "rb") as f:
            return f.read(8) == HDF5_SIGNATURE
    except OSError:
        return False


def _code(table_code: str) -> str:
    if table_code.startswith("format."):
        return "TB003-version"
    if table_code.startswith("factors."):
        return "TB002-factors"
    return "TB001-invalid"


def check_table(path: str | Path, out: Collector, config: CheckConfig) -> None:
    """TB001..TB004 on one table file.

    Parameters
    ----------
    path : path
    out : Collector
    config : CheckConfig
        ``factors`` and ``gridpoints`` thresholds for the factor identities.
    """
    file = str(path)
    out.ran_on(file, TABLE_CODES)
    try:
        findings = validate_table(path, thresholds=config.factor_thresholds())
    except TableError as exc:
        message = str(exc).removeprefix(f"{file}: ")
        out.add("TB004-unreadable", f"{message} [file.open]", file=file)
        return
    for f in findings:
        where = "" if f.path in (None, "/") else f"{f.path}: "
        out.add(
            _code(f.code),
            f"{where}{f.message} [{f.code}]",
            severity=f.severity,
            file=file,
            model=f.model or _model_of(f.path),
        )


def _model_of(path: str | None) -> str | None:
    """The model a table path is about (``/models/<name>/...``), if any."""
    if path and path.startswith("/models/"):
        return path.split("/")[2].split("@")[0]
    return None
