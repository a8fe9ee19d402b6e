"""``lsqi-prep validate``'s library call, kept under its former name.

:func:`lsqi_prep.table.validate_table` now re-checks the stored factors itself (with the
content checks of :func:`lsqi_prep.table.content_findings`); import it from there.
"""

from __future__ import annotations

from .table import validate_table as validate_file

__all__ = ["validate_file"]
