"""Small text inputs (manifests, configurations, id files, states), read with errors that name
the file: a missing file, a folder, an unreadable file or bytes that are not UTF-8 become the
project's errors (exit 2), never a bare OSError or UnicodeDecodeError."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ReadError


def read_text(
    path: str | os.PathLike, what: str = "file", error: type = ReadError, name: str | None = None
) -> str:
    """The UTF-8 text of ``path``.

    Parameters
    ----------
    path : path
    what : str
        How messages call the file (``"manifest"``, ``"id file"``, ...).
    error : ReadError subclass
        The error raised (with ``path=``), e.g. ManifestError for configuration files.
    name : str, optional
        How messages name the file (default: the path).
    """
    p = Path(path)
    path = path if name is None else name
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error("no such file", path=path) from None
    except IsADirectoryError:
        raise error("expected a file, found a directory", path=path) from None
    except UnicodeDecodeError as e:
        raise error(
            f"expected UTF-8 text, found byte 0x{e.object[e.start]:02x} at offset {e.start}",
            path=path,
        ) from None
    except OSError as e:
        raise error(f"cannot read the {what} ({e.strerror})", path=path) from None
