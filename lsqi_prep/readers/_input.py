"""One input of a reader: the bytes of a file, memory-mapped, and their SHA-256.

A reader that scans a whole file with numpy wants it as one buffer without reading it into
memory, and the table's provenance wants the file's digest.  :class:`MappedInput` maps the file
read-only and starts the SHA-256 on a second thread at once (``hashlib`` releases the GIL on
large buffers), so the digest costs the reader no wall-clock time on a machine with a core to
spare.  A text buffer (a test's ``io.StringIO``) is taken as its latin-1 bytes, with no digest.

Use it as a context manager, and let no array view of :attr:`MappedInput.buf` outlive the
``with`` block: the map is closed on exit (the frames of an error are cleared first, so that
the error reaches the caller rather than a ``BufferError``).
"""

from __future__ import annotations

import hashlib
import io
import mmap
import os
import threading
import traceback
from pathlib import Path

from ..errors import ReadError

__all__ = ["MappedInput"]


class MappedInput:
    """The bytes of a path (memory-mapped) or of a text buffer, with name and digest.

    Parameters
    ----------
    source : path or text buffer
    sha : bool
        Compute the file's SHA-256 (on a second thread, from the moment the file is mapped).

    Attributes
    ----------
    name : str
        The path as given, or the buffer's ``name`` (``"<stream>"`` when it has none).
    buf : mmap.mmap or bytes
        The file's bytes (``b""`` for an empty file).
    is_file : bool
        Whether the bytes come from a file (not a text buffer).
    """

    def __init__(self, source, *, sha: bool = True):
        self._map = None
        self._file = None
        self._thread = None
        self._sha = ""
        if isinstance(source, io.TextIOBase):
            self.name = getattr(source, "name", "<stream>")
            self.buf = source.read().encode("latin-1", errors="replace")
            self.is_file = False
            return
        if not isinstance(source, (str, os.PathLike)):
            raise TypeError(f"source: expected a path or a text buffer, found {type(source)}")
        self.name = str(source)
        self.is_file = True
        path = Path(source)
        if path.is_dir():
            raise ReadError("expected a file, found a directory", path=self.name)
        if not path.is_file():
            raise ReadError("no such file", path=self.name)
        try:
            self._file = open(path, "rb")
            if os.fstat(self._file.fileno()).st_size == 0:
                self.buf = b""
            else:
                self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
                self.buf = self._map
        except (OSError, ValueError) as e:  # unreadable, or not a file that maps
            self.close()
            raise ReadError(f"cannot read the file: {e}", path=self.name) from None
        if sha:
            self._thread = threading.Thread(target=self._hash, daemon=True)
            self._thread.start()

    def _hash(self):
        self._sha = hashlib.sha256(self.buf).hexdigest()

    @property
    def sha256(self) -> str:
        """Hex digest of the file ("" for a text buffer or when not asked for)."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        return self._sha

    def close(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self.buf = b""
        if self._map is not None:
            try:
                self._map.close()
            except BufferError:
                pass  # a view is still alive somewhere: the map closes when it goes
            self._map = None
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if tb is not None:
            # The frames of an error hold array views of the map: drop their locals so that
            # the map can be closed and the error, not a BufferError, reaches the caller.
            traceback.clear_frames(tb)
        self.close()
