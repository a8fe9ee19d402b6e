"""Validating a table: every finding about a file, its layout and its numbers.

:func:`validate_table` is what ``lsqi-prep validate`` and the table checks of ``lsqi-prep
check`` run: the walk of :mod:`.reader` (schema, types, storage, checksums), the derived
values, and :func:`~lsqi_prep.table.content_findings` with the factor identities in full.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..findings import Finding, errors
from .integrity import content_findings
from .reader import walk_file
from .schema import Schema, load_schema

__all__ = ["validate_table"]


def validate_table(
    path: str | Path,
    *,
    thresholds: Mapping[str, float] | None = None,
    schema: Schema | None = None,
) -> list[Finding]:
    """Check a table file against the schema and its own numbers, and list every problem.

    Checks the format name and version, that every required member is present with the right
    type (little-endian numbers, fixed-length ASCII strings) and consistent shapes, that every
    dataset is chunked with fletcher32 and only shuffle/gzip besides and has an intact chunk
    index, and re-reads every dataset (so checksums are verified).  When the structure is
    sound it also checks the content (:func:`~lsqi_prep.table.content_findings`, the factor
    identities computed in full) and the manifest digest.  A table without errors here is one
    that :func:`~lsqi_prep.table.read_table` (and so the runtime) accepts.

    Parameters
    ----------
    path : str or Path
    thresholds : mapping, optional
        Overrides of :data:`lsqi_prep.gsvd.THRESHOLDS` for the factor checks (``check``'s
        configuration); default MATH.md section 5.
    schema : Schema, optional

    Returns
    -------
    list of Finding
        Empty for a perfect table; ``info`` findings note unknown members.  Each has the
        ``path`` in the file it concerns.

    Raises
    ------
    TableError
        The file does not exist or cannot be opened as HDF5 at all (nothing to validate).
    """
    schema = load_schema() if schema is None else schema
    walk = walk_file(path, schema)
    findings = list(walk.findings)
    if any(not f.code.startswith("content.") for f in errors(findings)):
        return findings  # the layout is broken: the content cannot be assembled
    content = walk.content()
    findings += walk.derived_findings(content)
    findings += content_findings(content, thresholds=thresholds, sorted_rows=walk.sorted_rows)
    return findings
