"""A picture of a dispersed set (needs matplotlib, the ``plot`` extra): each nominal mode's
frequency against flight time, the band the dispersions span, mode swaps marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import pyplot


def plot_dispersions(view, path, *, title: str | None = None) -> Path:
    """Write a PNG of a :class:`~lsqi_prep.check.dispersions.DispersionView`.

    One line per nominal mode position (the i-th selected mode of each model) through the
    nominal frequencies, a shaded band from the lowest to the highest frequency its matches have
    in the dispersions, and a cross at every (flight time, frequency) where a dispersion's modes
    change order against the nominal's.

    Raises
    ------
    LsqiError
        When matplotlib is not installed.
    """
    plt = pyplot("--plot")
    names = [n for n, _ in view.models]
    times = np.array([t for _, t in view.models])
    k = max((view.mode_ids[n].size for n in names), default=0)
    fig, ax = plt.subplots(figsize=(9, 6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(k):
        nom = np.array(
            [view.nominal_hz[n][j] if j < view.nominal_hz[n].size else np.nan for n in names]
        )
        lo, hi = [], []
        for n in names:
            col = view.frequency_hz[n][:, j] if j < view.nominal_hz[n].size else np.array([])
            col = col[np.isfinite(col)]
            lo.append(col.min() if col.size else np.nan)
            hi.append(col.max() if col.size else np.nan)
        c = colors[j % len(colors)]
        ax.fill_between(times, lo, hi, color=c, alpha=0.25, linewidth=0)
        ax.plot(times, nom, "-o", color=c, markersize=3, linewidth=1, label=f"mode {j + 1}")
    swapped = [(d, n) for d, n, _ in view.swaps]
    if swapped:
        by = dict(view.models)
        xs, ys = [], []
        for _, n, involved in view.swaps:
            ids = view.mode_ids[n]
            for m in involved:
                j = int(np.flatnonzero(ids == m)[0])
                xs.append(by[n])
                ys.append(view.nominal_hz[n][j])
        ax.plot(xs, ys, "kx", markersize=9, label=f"mode swap ({len(swapped)})")
    ax.set_xlabel("flight time (s)")
    ax.set_yscale("log")
    ax.set_ylabel("frequency (Hz)")
    n_disp = len(view.dispersions)
    ax.set_title(title or f"nominal and {n_disp} dispersion(s): band = range over dispersions")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)
    return out
