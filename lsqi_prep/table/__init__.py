"""The lookup table file: the only package that touches HDF5, driven by ``schemas/``.

One module per concept, data flowing one way:

- :mod:`.schema`     the layout as data (``schemas/table-1.yaml``) and its documentation;
- :mod:`.records`    the content as plain data (:class:`TableContent`, :class:`TableModel`,
  :class:`TableTransition`);
- :mod:`.layout`     the schema expanded for one table (member paths, fields, dimensions);
- :mod:`.integrity`  what the numbers must satisfy (:func:`content_findings`), shared by
  writing, loading and validation;
- :mod:`.writer`     :func:`write_table` (atomic, reproducible, refuses what would not
  validate);
- :mod:`.reader`     :func:`read_table` (refuses a damaged or inconsistent table, naming the
  dataset);
- :mod:`.validator`  :func:`validate_table` (every finding, for ``validate`` and ``check``).

Findings are :class:`lsqi_prep.findings.Finding` records.
"""

from __future__ import annotations

from ..findings import Finding
from .integrity import content_findings, factor_findings
from .reader import read_table
from .records import TableContent, TableModel, TableTransition
from .schema import Schema, load_schema
from .validator import validate_table
from .writer import write_table

__all__ = [
    "Finding",
    "Schema",
    "TableContent",
    "TableModel",
    "TableTransition",
    "content_findings",
    "factor_findings",
    "load_schema",
    "read_table",
    "validate_table",
    "write_table",
]
