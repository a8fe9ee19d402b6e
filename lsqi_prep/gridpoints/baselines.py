"""What a selection is compared with: the best of many random point sets of the same size, and
evenly spaced points (along the vehicle axis when coordinates are known)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..arrays import frozen
from ..errors import SelectionError
from .linalg import svals
from .quality import check_blocks, quality_from_svals


@dataclasses.dataclass(frozen=True, eq=False)
class RandomBaseline:
    """Condition numbers of random point sets of one size.

    Attributes
    ----------
    cond : (n_sets, n_models) float64
    worst_cond : (n_sets,) float64
        Worst model per set.
    best_worst_cond : float
        ``min(worst_cond)``: the best random set.
    median_worst_cond : float
    """

    cond: np.ndarray
    worst_cond: np.ndarray
    best_worst_cond: float
    median_worst_cond: float


def random_baseline(blocks, count: int, n_sets: int, rng: np.random.Generator) -> RandomBaseline:
    """Condition numbers of ``n_sets`` random sets of ``count`` candidate points.

    Parameters
    ----------
    blocks : list of (n_points, n_comp, k_j) float64
    count : int
        Points per set (drawn without replacement).
    n_sets : int
    rng : numpy.random.Generator
    """
    blocks = check_blocks(blocks)
    n = blocks[0].shape[0]
    if not (1 <= int(count) <= n):
        raise SelectionError(f"count: expected 1..{n} (candidate points), found {count}")
    if int(n_sets) < 1:
        raise SelectionError(f"n_sets: expected >= 1, found {n_sets}")
    ks = [b.shape[2] for b in blocks]
    cond = np.empty((int(n_sets), len(blocks)))
    for i in range(int(n_sets)):
        idx = rng.choice(n, size=int(count), replace=False)
        cond[i] = quality_from_svals([svals(b, idx) for b in blocks], ks, 0, 0).cond
    worst = cond.max(axis=1)
    return RandomBaseline(
        cond=frozen(cond),
        worst_cond=frozen(worst),
        best_worst_cond=float(worst.min()),
        median_worst_cond=float(np.median(worst)),
    )


# --------------------------------------------------------------------------- evenly spaced
def evenly_spaced(n_points: int, count: int, coordinate=None) -> np.ndarray:
    """Positions of ``count`` evenly spaced candidates.

    Parameters
    ----------
    n_points : int
        Number of candidates (in the candidate list's order, i.e. sorted by id).
    count : int
    coordinate : (n_points,) float64, optional
        Axial coordinate of each candidate; when given, each of ``count`` equally spaced
        coordinate values from min to max takes the nearest unused candidate.

    Returns
    -------
    (count,) int64, sorted by position along the list or the coordinate.
    """
    if not (1 <= count <= n_points):
        raise SelectionError(f"count: expected 1..{n_points} (candidate points), found {count}")
    if coordinate is None:
        return np.unique(np.rint(np.linspace(0, n_points - 1, count)).astype(np.int64))
    x = np.asarray(coordinate, dtype=np.float64).reshape(-1)
    order = np.argsort(x, kind="stable")
    xs = x[order]
    used = np.zeros(n_points, dtype=bool)
    chosen = []
    for t in np.linspace(xs[0], xs[-1], count):
        p = int(np.searchsorted(xs, t))
        lo, hi = p - 1, p
        # Walk outward to the nearest unused sorted position (count <= n: one exists).
        while lo >= 0 and used[lo]:
            lo -= 1
        while hi < n_points and used[hi]:
            hi += 1
        if hi >= n_points or (lo >= 0 and t - xs[lo] <= xs[hi] - t):
            pick = lo
        else:
            pick = hi
        used[pick] = True
        chosen.append(pick)
    return order[np.sort(np.array(chosen, dtype=np.int64))]


def axial_coordinate(xyz, axis_direction) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    centred = xyz - xyz.mean(axis=0)
    if axis_direction is None:
        # Principal direction of the point cloud: a launch vehicle is long and slender.
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        d = vt[0]
    else:
        d = np.asarray(axis_direction, dtype=np.float64).reshape(3)
        nrm = np.linalg.norm(d)
        if not (np.isfinite(nrm) and nrm > 0):
            raise SelectionError(f"axis_direction: expected a nonzero 3-vector, found {d}")
        d = d / nrm
    return centred @ d
