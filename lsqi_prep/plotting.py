"""matplotlib for the PNG plots (``pick --plot``, ``check --plot``), imported when a plot is
drawn: it is the optional ``plot`` extra, and importing it costs start-up time."""

from __future__ import annotations

from pathlib import Path

from .errors import LsqiError


def pyplot(what: str):
    """``matplotlib.pyplot`` with the non-interactive Agg backend.

    Raises
    ------
    LsqiError
        When matplotlib is not installed, naming ``what`` needs it.
    """
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - exercised only without matplotlib
        raise LsqiError(
            f"{what} needs matplotlib: install it (pip install 'lsqi-prep[plot]')"
        ) from exc
    return plt


def png_path(path) -> Path:
    """``path`` as a :class:`~pathlib.Path`; the plot is a PNG, so its name must end in
    ``.png`` (any case).

    Raises
    ------
    LsqiError
        Another name (``modes.svg`` would hold PNG bytes under a name that promises SVG).
    """
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise LsqiError(
            f"--plot: expected a file name ending in .png (the plot is a PNG), found {str(path)!r}"
        )
    return p
