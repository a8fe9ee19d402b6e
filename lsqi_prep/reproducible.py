"""Reproducible builds: the table time that ``SOURCE_DATE_EPOCH`` fixes.

Its own small module (the standard library only), because a dispersed build's coordinator
reads it to send with every task without importing the build itself.
"""

from __future__ import annotations

import datetime
import os

from .errors import LsqiError


def source_date_utc(environ=os.environ) -> str | None:
    """The table time that ``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC) fixes, or None.

    A build with it set writes the same bytes whatever the clock says.
    """
    value = environ.get("SOURCE_DATE_EPOCH")
    if not value:
        return None
    if not value.isdigit():
        raise LsqiError(f"SOURCE_DATE_EPOCH: expected seconds since 1970, found {value!r}")
    stamp = datetime.datetime.fromtimestamp(int(value), datetime.UTC)
    return stamp.strftime("%Y-%m-%dT%H:%M:%SZ")
