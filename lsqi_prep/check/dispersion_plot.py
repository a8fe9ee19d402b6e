"""A picture of a dispersed set (needs matplotlib, the ``plot`` extra): each nominal mode's
frequency against flight time, the band the dispersions span, mode swaps marked, the lines
broken at every event (segment boundary)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import png_path, pyplot


def _label(ids: list) -> str:
    """``"mode 7"``, or ``"modes 7, 9"`` for a position whose nominal mode id changes."""
    distinct = list(dict.fromkeys(ids))
    return f"mode{'s' if len(distinct) > 1 else ''} {', '.join(map(str, distinct))}"


def plot_dispersions(view, path, *, title: str | None = None) -> Path:
    """Write a PNG of a :class:`~lsqi_prep.check.dispersions.DispersionView` (the picture of
    :func:`figure_of`).

    Raises
    ------
    LsqiError
        When ``path`` does not end in ``.png``, or matplotlib is not installed.
    """
    out = png_path(path)
    plt = pyplot("--plot")
    fig = figure_of(view, title=title)
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)
    return out


def figure_of(view, *, title: str | None = None):
    """The matplotlib figure of a :class:`~lsqi_prep.check.dispersions.DispersionView`.

    One line per nominal mode position (the i-th selected mode of each model) through the
    nominal frequencies, a shaded band from the lowest to the highest frequency its matches have
    in the dispersions, and a cross at every (flight time, frequency) where a dispersion's modes
    change order against the nominal's.  The legend names the modes by the nominal's mode ids,
    as the text report does.  Lines and bands stop at an event (the next segment selects its
    modes afresh, so the i-th mode after it is another mode); a dashed line marks the event.

    Raises
    ------
    LsqiError
        When matplotlib is not installed.
    """
    plt = pyplot("--plot")
    by = dict(view.models)
    segments = view.segments or [(tuple(n for n, _ in view.models), None)]
    k = max((ids.size for ids in view.mode_ids.values()), default=0)
    fig, ax = plt.subplots(figsize=(9, 6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(k):
        c = colors[j % len(colors)]
        ids = [int(view.mode_ids[n][j]) for n, _ in view.models if j < view.mode_ids[n].size]
        label = _label(ids)
        for names, _ in segments:
            names = [n for n in names if j < view.nominal_hz[n].size]
            if not names:
                continue
            times = [by[n] for n in names]
            nom = [view.nominal_hz[n][j] for n in names]
            lo, hi = [], []
            for n in names:
                col = view.frequency_hz[n][:, j]
                col = col[np.isfinite(col)]
                lo.append(col.min() if col.size else np.nan)
                hi.append(col.max() if col.size else np.nan)
            ax.fill_between(times, lo, hi, color=c, alpha=0.25, linewidth=0)
            ax.plot(times, nom, "-o", color=c, markersize=3, linewidth=1, label=label)
            label = None  # one legend entry per mode position
    for names, event in segments:
        if event is not None:
            ax.axvline(by[names[0]], color="0.4", linestyle="--", linewidth=0.8)
            ax.annotate(
                event,
                (by[names[0]], 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -3),
                textcoords="offset points",
                va="top",
                fontsize=7,
                color="0.3",
                rotation=90,
            )
    if view.swaps:
        xs, ys = [], []
        for _, n, involved in view.swaps:
            ids = view.mode_ids[n]
            for m in involved:
                j = int(np.flatnonzero(ids == m)[0])
                xs.append(by[n])
                ys.append(view.nominal_hz[n][j])
        ax.plot(xs, ys, "kx", markersize=9, label=f"mode swap ({len(view.swaps)})")
    ax.set_xlabel("flight time (s)")
    ax.set_yscale("log")
    ax.set_ylabel("frequency (Hz)")
    n_disp = len(view.dispersions)
    ax.set_title(title or f"nominal and {n_disp} dispersion(s): band = range over dispersions")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    return fig
