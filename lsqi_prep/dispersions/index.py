"""``index.json``: what a dispersed build wrote, one entry per dispersion.

Layout (format ``lsqi-prep-dispersions/1``)::

    {
      "format": "lsqi-prep-dispersions/1",
      "manifest": "/abs/flight.yaml", "manifest_sha256": "...", "tool_version": "0.1.0",
      "nominal": 0,
      "gridpoints": {"selection": "joint", "method": "auto", "over": [0, 1, 2], "ids": [...],
                     "worst_cond": 12.3, "cond": {"0/t000": 4.1, ...},
                     "groups": [{"name": "stack", "models": ["t000", ...], "ids": [...],
                                 "worst_cond": 12.3}, ...],
                     "chosen": {"points": {"t000": [...], ...}, "notes": {"t000": {...}}},
                     "sha256": "..."},
      "dispersions": [
        {"id": 0, "nominal": true, "table": "0.h5", "status": "ok", "sha256": "...",
         "inputs": {"/abs/d000/t000.f06": "..."}, "findings": 0, "message": null,
         "gridpoints": {...}},
        ...
      ],
      "summary": {"ok": 199, "failed": 1}
    }

A joint selection is made per group of models sharing a list (a segment between topology
events by default); ``ids`` is every point chosen for some group, ``worst_cond`` the worst over
the groups; ``chosen`` is the choice itself (each model's points and the notes its tables
record), which ``--resume`` keeps when its sample's inputs are unchanged, and ``sha256`` its
digest.  ``table`` is relative to the folder of ``index.json``; ``sha256`` is the table
file's digest; ``inputs`` the digests of every input file of the dispersion; ``findings`` the
number of warnings the build reported; ``message`` says why a dispersion ``failed`` (null when
``ok``).
The entries are in the manifest's order (nominal first), so two builds of one set give the
same index.  Only the JSON layout is here: :mod:`.batch` writes it, the runtime reads it.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..atomic import atomic_text
from ..errors import TableError
from ..textio import read_text

FORMAT = "lsqi-prep-dispersions/1"
NAME = "index.json"


def write_index(folder: str | Path, doc: dict) -> Path:
    """Write ``folder/index.json`` atomically; returns its path."""
    path = Path(folder) / NAME
    with atomic_text(path) as f:
        f.write(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def read_index(path: str | Path) -> dict:
    """The index at ``path`` (a folder or its ``index.json``).

    Raises
    ------
    TableError
        Not JSON, or not an index of this format (naming the file).
    """
    path = Path(path)
    if path.is_dir():
        path = path / NAME
    text = read_text(path, "index")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise TableError(f"{path}: not JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise TableError(f"{path}: expected an index of format {FORMAT!r}, found {found!r}")
    entries = doc.get("dispersions")
    if not isinstance(entries, list) or not all(
        isinstance(e, dict) and "id" in e and "table" in e and "status" in e for e in entries
    ):
        raise TableError(f"{path}: 'dispersions' must be a list of {{id, table, status, ...}}")
    return doc
