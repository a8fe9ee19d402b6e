"""What a worker needs before its first task, made ready where workers start.

The process pool's server (``forkserver``) imports this module before it forks the workers, and
a Dask worker imports it when the engine connects: the task functions and the build's modules
they import when they run (:mod:`.tasks`), every reader (the registry imports them on first use)
and the table schema (parsed on first use) are then in place before the first task instead of
inside each worker's first task.
"""

from __future__ import annotations

from .. import build, load
from ..readers import formats
from ..table import load_schema
from . import tasks

__all__ = ["build", "load", "tasks"]

formats()
load_schema()
