"""A picture of a gridpoint selection (needs matplotlib, the ``plot`` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SelectionError
from ..plotting import png_path, pyplot


def plot_selection(
    result,
    point_ids,
    xyz,
    path,
    *,
    axis_direction=None,
    title: str | None = None,
    label_first: int = 30,
) -> Path:
    """Write a PNG: the vehicle's points with the chosen ones marked, and conditioning per model.

    Parameters
    ----------
    result : SelectionResult
    point_ids : (n,) int
        Points to draw (all vehicle points or the candidates).
    xyz : (n, 3) float64
        Their basic coordinates (model length units).
    path : str or Path
        Output PNG file.
    axis_direction : (3,) float64, optional
        Vehicle axis (default: principal direction of ``xyz``); the left panel plots the axial
        coordinate against the lateral coordinate of largest spread.
    title : str, optional
    label_first : int
        Chosen points labelled with their order (the first ``label_first``).

    Returns
    -------
    Path

    Raises
    ------
    LsqiError
        When matplotlib is not installed.
    """
    plt = pyplot("plot_selection")

    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if xyz.shape[0] != pids.size:
        raise SelectionError(f"xyz: expected {pids.size} rows (point_ids), found {xyz.shape[0]}")
    centred = xyz - xyz.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    if axis_direction is None:
        ax_dir = vt[0]
    else:
        ax_dir = np.asarray(axis_direction, dtype=np.float64).reshape(3)
        ax_dir = ax_dir / np.linalg.norm(ax_dir)
    if ax_dir[np.argmax(np.abs(ax_dir))] < 0:
        ax_dir = -ax_dir  # the axis points along the basic axis it is closest to
    along = centred @ ax_dir
    lateral_dirs = centred - np.outer(along, ax_dir)
    axial = xyz @ ax_dir  # basic-frame position along the axis, as `pick` prints it
    _, _, vl = np.linalg.svd(lateral_dirs, full_matrices=False)
    # The lateral part only: on a straight stick model it is 0, not a tilted copy of the axis.
    lateral = lateral_dirs @ vl[0]

    pos = {int(p): i for i, p in enumerate(pids.tolist())}
    sel = [pos[int(p)] for p in result.point_ids if int(p) in pos]
    even = [pos[int(p)] for p in result.evenly_spaced_ids if int(p) in pos]

    fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [2, 1]})
    a0.scatter(axial, lateral, s=6, c="0.75", label="points")
    a0.scatter(
        axial[even],
        lateral[even],
        s=30,
        facecolors="none",
        edgecolors="tab:blue",
        label="evenly spaced",
    )
    how = result.method + (" + exchange" if result.refined else "")
    a0.scatter(axial[sel], lateral[sel], s=30, c="tab:red", label=f"chosen ({how})")
    for rank, i in enumerate(sel[:label_first]):
        a0.annotate(
            str(rank + 1),
            (axial[i], lateral[i]),
            fontsize=7,
            xytext=(2, 3),
            textcoords="offset points",
        )
    a0.set_xlabel("position along the vehicle axis (basic frame)")
    a0.set_ylabel("lateral offset from the axis")
    a0.legend(loc="best", fontsize=8)

    names = list(result.model_names)
    xs = np.arange(len(names))
    w = 0.27
    for off, q, lab, col in (
        (-w, result.chosen, "chosen", "tab:red"),
        (0.0, result.evenly_spaced, "evenly spaced", "tab:blue"),
        (w, result.all_candidates, "all candidates", "0.5"),
    ):
        vals = np.where(np.isfinite(q.cond), q.cond, np.nan)
        a1.bar(xs + off, vals, width=w, label=lab, color=col)
    a1.set_yscale("log")
    a1.set_xticks(xs, names, rotation=45, ha="right", fontsize=8)
    a1.set_ylabel("condition number of the fit")
    a1.legend(fontsize=8)
    fig.suptitle(title or f"{result.chosen.n_points} points, {result.chosen.n_rows} rows")
    fig.tight_layout()
    out = png_path(path)
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)
    return out
