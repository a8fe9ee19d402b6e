"""Small array helpers shared by the frozen records (ModeSet, Geometry, factors, selections)."""

from __future__ import annotations

import numpy as np


def frozen(a) -> np.ndarray:
    """``a`` as a C-contiguous array that cannot be written to (a view where possible).

    Records are frozen dataclasses; freezing their arrays too means no caller can change a
    record's content behind its back.
    """
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a
