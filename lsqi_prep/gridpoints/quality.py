"""How good a set of fit gridpoints is: per-model blocks of mode shapes at the candidates, and
the conditioning of each model's fit matrix (condition number, smallest singular value, log
det).  The blocks are the common currency of the engines: for model ``j`` an array
``(n_points, n_comp, k_j)`` holding each candidate point's selected components.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..arrays import frozen
from ..errors import SelectionError
from . import DEFAULT_COMPONENTS
from .linalg import RANK_RTOL, svals


# --------------------------------------------------------------------------- blocks from modes
def candidate_blocks(
    modesets: Sequence,
    point_ids,
    components: Sequence[int] = DEFAULT_COMPONENTS,
) -> list[np.ndarray]:
    """The per-model candidate blocks from mode sets.

    Parameters
    ----------
    modesets : sequence of ModeSet
        The models that take part, in fit units: mass-normalized and, when rotations are
        requested, their rotational rows multiplied by the length scale
        (:meth:`lsqi_prep.modeset.ModeSet.scale_rotations`, which
        :func:`lsqi_prep.prepare.prepare_model` applies), so that the blocks are the rows the
        build's fit matrices hold.
    point_ids : (n_points,) int
        Candidate points; every model must have all ``components`` at each of them.
    components : sequence of int
        Components 1..6 (T1 T2 T3 R1 R2 R3).  Default ``(2, 3)``, the lateral translations.

    Returns
    -------
    list of (n_points, n_comp, k_j) float64
        One block array per model, components in the order given.

    Raises
    ------
    SelectionError
        Bad components, or a model lacking DOFs (the message names the model and the first
        missing ``point.component``).
    """
    comps = np.asarray(list(components), dtype=np.int64).reshape(-1)
    if comps.size == 0:
        raise SelectionError("components: expected at least one of 1..6, found none")
    if np.any((comps < 1) | (comps > 6)) or np.unique(comps).size != comps.size:
        raise SelectionError(
            f"components: expected distinct components in 1..6, found {comps.tolist()}"
        )
    if len(modesets) == 0:
        raise SelectionError("modesets: expected at least one mode set, found none")
    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    nc = comps.size
    dofs = np.column_stack([np.repeat(pids, nc), np.tile(comps, pids.size)])
    blocks = []
    for ms in modesets:
        rows = ms.dof_index(dofs)
        blocks.append(ms.shapes[rows].reshape(pids.size, nc, ms.n_modes).copy())
    return blocks


@dataclasses.dataclass(frozen=True, eq=False)
class FitQuality:
    """Conditioning of the fit matrix (selected rows x k_j columns) per model.

    Attributes
    ----------
    n_points, n_rows : int
        Points and rows (points x components) in the fit.
    cond : (n_models,) float64
        2-norm condition number; ``inf`` when rank < k_j.
    sigma_min : (n_models,) float64
        Smallest (k_j-th) singular value; 0 when there are fewer rows than modes.
    log_det : (n_models,) float64
        ``log det(Phi_S^T Phi_S)`` = 2 sum log sigma; ``-inf`` when singular.
    """

    n_points: int
    n_rows: int
    cond: np.ndarray
    sigma_min: np.ndarray
    log_det: np.ndarray

    @property
    def worst_cond(self) -> float:
        return float(np.max(self.cond))


# --------------------------------------------------------------------------- argument checks
def check_blocks(blocks) -> list[np.ndarray]:
    if isinstance(blocks, np.ndarray):
        blocks = [blocks]
    blocks = list(blocks)
    if not blocks:
        raise SelectionError("blocks: expected at least one model, found none")
    out = []
    shape0 = None
    for j, b in enumerate(blocks):
        a = np.asarray(b, dtype=np.float64)
        if a.ndim != 3:
            raise SelectionError(
                f"blocks[{j}]: expected (n_points, n_comp, n_modes), found shape {a.shape}"
            )
        if shape0 is None:
            shape0 = a.shape[:2]
        elif a.shape[:2] != shape0:
            raise SelectionError(
                f"blocks[{j}]: expected {shape0[0]} points x {shape0[1]} components like "
                f"blocks[0], found {a.shape[0]} x {a.shape[1]}"
            )
        if a.shape[2] == 0:
            raise SelectionError(f"blocks[{j}]: the model has no modes")
        # min and max propagate NaN and show inf: two streaming passes, no temporary.
        if a.size and not (np.isfinite(np.min(a)) and np.isfinite(np.max(a))):
            raise SelectionError(f"blocks[{j}]: mode shapes contain NaN or inf")
        out.append(a)
    return out


def min_points(blocks) -> int:
    c = blocks[0].shape[1]
    return math.ceil(max(b.shape[2] for b in blocks) / c)


def quality_from_svals(svals: list[np.ndarray], ks: list[int], n_points, n_rows) -> FitQuality:
    cond, smin, ld = [], [], []
    for s, k in zip(svals, ks, strict=True):
        if s.size < k or s[k - 1] <= RANK_RTOL * s[0] or s[0] == 0:
            cond.append(np.inf)
            smin.append(float(s[k - 1]) if s.size >= k else 0.0)
            ld.append(-np.inf)
        else:
            cond.append(float(s[0] / s[k - 1]))
            smin.append(float(s[k - 1]))
            ld.append(float(2.0 * np.sum(np.log(s[:k]))))
    return FitQuality(
        n_points=int(n_points),
        n_rows=int(n_rows),
        cond=frozen(np.array(cond)),
        sigma_min=frozen(np.array(smin)),
        log_det=frozen(np.array(ld)),
    )


def fit_quality(blocks, index) -> FitQuality:
    """Condition number, smallest singular value and log det of each model's fit matrix.

    Parameters
    ----------
    blocks : list of (n_points, n_comp, k_j) float64
    index : (m,) int
        Positions of the points in the fit (all candidates: ``np.arange(n_points)``).
    """
    blocks = check_blocks(blocks)
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    c = blocks[0].shape[1]
    sv = [svals(b, idx) for b in blocks]
    return quality_from_svals(sv, [b.shape[2] for b in blocks], idx.size, idx.size * c)


def worst_cond(blocks, idx) -> float:
    q = quality_from_svals([svals(b, idx) for b in blocks], [b.shape[2] for b in blocks], 0, 0)
    return q.worst_cond
