"""Which gridpoints the build fits on: explicit lists or automatic selection.

The build hands over every model's loaded mode set; this module returns the point ids to use,
in order.  With explicit ids each model keeps the listed points it has (across a staging event
the upper-stage models have fewer); a listed id that no model has is an error.
"""

from __future__ import annotations

import numpy as np

from .errors import SelectionError, listed


def choose_gridpoints(man, loaded) -> tuple[list[int], dict]:
    """``(point_ids, notes)`` for a manifest and its loaded models (build.LoadedModel list)."""
    spec = man.gridpoints
    if spec.method == "explicit":
        return _explicit(spec.ids, loaded), {"gridpoint_method": "explicit"}
    from .select_build import auto_gridpoints

    return auto_gridpoints(man, loaded)


def _explicit(ids, loaded) -> list[int]:
    have = set()
    for lm in loaded:
        have.update(lm.modes.point_ids.tolist())
    missing = [p for p in ids if p not in have]
    if missing:
        raise SelectionError(
            f"gridpoints: {len(missing)} listed id(s) are in none of the models: "
            f"{listed(missing, 10)}"
        )
    return [int(p) for p in np.asarray(ids, dtype=np.int64)]
