"""Automatic gridpoint selection for the LSQI fit (MATH.md section 6).

The fit at a transition uses the new mode set's shapes at a few gridpoints.  Those rows must be
well conditioned for every model that takes part, so the selection works on a list of per-model
*blocks*: for model ``j`` an array ``(n_points, n_comp, k_j)`` holding each candidate point's
selected components (one block of ``n_comp`` rows per point) for the model's ``k_j`` modes.
All models share the candidate points and components; their mode counts may differ.

Methods (all return points in the order chosen; every prefix is itself a selection):

``"dopt"`` (default)
    Greedy forward D-optimal design: add the point that most increases
    ``sum_j log det(Phi_Sj^T Phi_Sj)``.  Until a model's selected rows reach rank ``k_j`` its
    information matrix is singular; then the criterion is the volume of the selected rows (the
    determinant of their Gram matrix ``Phi_S Phi_S^T``), whose greedy maximization with one row
    per point is exactly QR column pivoting on ``S^T``.  Scores are exact; the step uses lazy
    evaluation (each model's gain can only shrink as rows are added, so a stale gain is an
    upper bound) with a full vectorized re-scoring whenever a model changes phase.  Each
    candidate carries a c x c state per model that a pick changes by a rank-c downdate,
    applied only when the candidate is re-scored (see ``_Model``).
``"efi"``
    Kammer's Effective Independence: backward elimination from all candidates, removing the
    points whose removal loses least ``log det`` (``-log det(I - U_b U_b^T)`` with ``U`` the
    orthonormal left singular vectors; for one row per point this is the classic leverage
    ordering).  Removes a fraction of the surplus per pass, one point at a time near the end.
``"qr"``
    QR column pivoting (``scipy.linalg.qr(..., pivoting=True)``) on the stacked ``S_j^T`` of
    all models; a point enters when the first of its rows is pivoted.  After the pivots run out
    of rank the pivoting restarts on the remaining candidates.

By default a point-exchange pass then lowers the worst condition number (see ``refine`` in
:func:`select_points`): the determinant criterion favours repeated support points (neighbouring
grids at each antinode), which the condition number of the fit does not reward.

Never form normal equations for the scores: condition numbers and log determinants come from
singular values of the selected rows.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from .arrays import frozen
from .errors import SelectionError

#: Default components: the two lateral translations.
DEFAULT_COMPONENTS = (2, 3)
METHODS = ("dopt", "efi", "qr")

# Singular values below _RANK_RTOL * largest count as zero (a fit with cond > 1e10 is useless:
# MATH.md fails it above 1e8).
_RANK_RTOL = 1e-10
# Eigenvalue floor (relative to the largest squared row norm) for volume gains of rank-deficient
# blocks: each missing direction costs log(1e-24) ~ -55, far below any real volume change.
_FLOOR_REL = 1e-24
# Candidates scored per lazy-evaluation batch, and points per chunk of a full re-scoring.
_LAZY_BATCH = 32
_CHUNK = 8192
# Fit figures of more rows than this use the Gram path of _svals_tall (guarded by condition).
_GRAM_ROWS = 50_000
_GRAM_MAX_COND = 1e3
# A downdated candidate state is recomputed from the rows once downdating may have cancelled
# more than this fraction of it (rounding error then at most ~1e-13 relative).
_CANCEL = 1e-3
# Steps of downdates kept pending before a streaming pass brings every candidate up to date.
_MAX_PENDING = 8


# --------------------------------------------------------------------------- blocks from modes
def candidate_blocks(
    modesets: Sequence,
    point_ids,
    components: Sequence[int] = DEFAULT_COMPONENTS,
    length_scale: float | None = None,
) -> list[np.ndarray]:
    """The per-model candidate blocks from mode sets.

    Parameters
    ----------
    modesets : sequence of ModeSet
        The models that take part (already mass-normalized as the caller needs).
    point_ids : (n_points,) int
        Candidate points; every model must have all ``components`` at each of them.
    components : sequence of int
        Components 1..6 (T1 T2 T3 R1 R2 R3).  Default ``(2, 3)``, the lateral translations.
    length_scale : float, optional
        Characteristic length (model length units) that multiplies rotational rows (components
        4..6) so they carry displacement units.  Required when a rotation is requested.

    Returns
    -------
    list of (n_points, n_comp, k_j) float64
        One block array per model, components in the order given.

    Raises
    ------
    SelectionError
        Bad components, a rotation without a length scale, or a model lacking DOFs (the
        message names the model and the first missing ``point.component``).
    """
    comps = np.asarray(list(components), dtype=np.int64).reshape(-1)
    if comps.size == 0:
        raise SelectionError("components: expected at least one of 1..6, found none")
    if np.any((comps < 1) | (comps > 6)) or np.unique(comps).size != comps.size:
        raise SelectionError(
            f"components: expected distinct components in 1..6, found {comps.tolist()}"
        )
    rot = comps >= 4
    if np.any(rot):
        if length_scale is None:
            raise SelectionError(
                f"components: rotations {comps[rot].tolist()} have other units than "
                "translations; give length_scale (a characteristic length in model units) "
                "to scale the rotational rows"
            )
        if not (np.isfinite(length_scale) and length_scale > 0):
            raise SelectionError(
                f"length_scale: expected a finite length > 0, found {length_scale!r}"
            )
    if len(modesets) == 0:
        raise SelectionError("modesets: expected at least one mode set, found none")
    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    nc = comps.size
    dofs = np.column_stack([np.repeat(pids, nc), np.tile(comps, pids.size)])
    blocks = []
    for ms in modesets:
        rows = ms.dof_index(dofs)
        blk = ms.shapes[rows].reshape(pids.size, nc, ms.n_modes).copy()
        if np.any(rot):
            blk[:, rot, :] *= float(length_scale)
        blocks.append(blk)
    return blocks


# --------------------------------------------------------------------------- result records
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


@dataclasses.dataclass(frozen=True, eq=False)
class SelectionResult:
    """A gridpoint selection and how good it is.

    Attributes
    ----------
    point_ids : (m,) int64
        Chosen points in the order chosen (forced points first).
    index : (m,) int64
        Their positions in the candidate list.
    method : str
        ``"dopt"``, ``"efi"`` or ``"qr"``.
    stop : str
        ``"count"`` (the requested or default count) or ``"max_cond"`` (condition target met).
    refined : bool
        Whether the condition-number exchange pass ran (``point_ids`` is then no longer the
        method's raw order: exchanged points take the place of the ones they replaced).
    forced : (n_forced,) int64
        Forced points (a prefix of ``point_ids``).
    model_names : tuple of str
    chosen : FitQuality
        The selection.
    before_refinement : FitQuality
        The method's own choice before the exchange pass (same as ``chosen`` if none ran).
    all_candidates : FitQuality
        Every candidate (the best attainable sigma_min, typically the best condition).
    evenly_spaced : FitQuality
        The same number of evenly spaced candidates, for comparison.
    evenly_spaced_ids : (m,) int64
    """

    point_ids: np.ndarray
    index: np.ndarray
    method: str
    stop: str
    refined: bool
    forced: np.ndarray
    model_names: tuple
    chosen: FitQuality
    before_refinement: FitQuality
    all_candidates: FitQuality
    evenly_spaced: FitQuality
    evenly_spaced_ids: np.ndarray

    def summary(self) -> dict:
        """Plain-Python figures (for logs and JSON)."""

        def fq(q: FitQuality) -> dict:
            return {
                "n_points": q.n_points,
                "n_rows": q.n_rows,
                "cond": dict(zip(self.model_names, q.cond.tolist(), strict=True)),
                "sigma_min": dict(zip(self.model_names, q.sigma_min.tolist(), strict=True)),
                "log_det": dict(zip(self.model_names, q.log_det.tolist(), strict=True)),
            }

        return {
            "method": self.method,
            "stop": self.stop,
            "refined": self.refined,
            "point_ids": self.point_ids.tolist(),
            "forced": self.forced.tolist(),
            "chosen": fq(self.chosen),
            "before_refinement": fq(self.before_refinement),
            "all_candidates": fq(self.all_candidates),
            "evenly_spaced": fq(self.evenly_spaced),
        }


# --------------------------------------------------------------------------- argument checks
def _check_blocks(blocks) -> list[np.ndarray]:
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


def _min_points(blocks) -> int:
    c = blocks[0].shape[1]
    return math.ceil(max(b.shape[2] for b in blocks) / c)


# --------------------------------------------------------------------------- quality figures
def _svals(blk: np.ndarray, idx: np.ndarray) -> np.ndarray:
    n, c, k = blk.shape
    if idx.size == n and idx.size > 0 and np.array_equal(idx, np.arange(n)):
        x = blk.reshape(n * c, k)  # every candidate in order: a view, no copy
    else:
        x = blk[idx].reshape(-1, k)
    if x.shape[0] == 0:
        return np.zeros(0)
    if x.shape[0] > _GRAM_ROWS and x.shape[0] > 2 * k:
        return _svals_tall(x)
    if x.shape[0] > 2 * x.shape[1]:
        # Tall: singular values of the triangular factor (QR is backward stable; no A^T A).
        x = np.linalg.qr(x, mode="r")
    return scipy.linalg.svdvals(x)


def _svals_tall(x: np.ndarray) -> np.ndarray:
    """Singular values of a very tall ``x`` without copying it.

    From the k x k Gram ``x^T x`` when that is well conditioned (relative error of the
    smallest singular value about ``eps * cond^2 / 2 <= 1e-10``), else from the triangular
    factor of a QR done in row chunks (TSQR: backward stable, one chunk copied at a time).
    """
    k = x.shape[1]
    lam = scipy.linalg.eigvalsh(x.T @ x, check_finite=False)[::-1]
    if lam[0] > 0 and lam[-1] > _GRAM_MAX_COND**-2 * lam[0]:
        return np.sqrt(lam)
    step = max(_CHUNK, 4 * k)
    r = np.zeros((0, k))
    for lo in range(0, x.shape[0], step):
        r = np.linalg.qr(np.vstack([r, x[lo : lo + step]]), mode="r")
    return scipy.linalg.svdvals(r)


def _quality_from_svals(svals: list[np.ndarray], ks: list[int], n_points, n_rows) -> FitQuality:
    cond, smin, ld = [], [], []
    for s, k in zip(svals, ks, strict=True):
        if s.size < k or s[k - 1] <= _RANK_RTOL * s[0] or s[0] == 0:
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
    blocks = _check_blocks(blocks)
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    c = blocks[0].shape[1]
    sv = [_svals(b, idx) for b in blocks]
    return _quality_from_svals(sv, [b.shape[2] for b in blocks], idx.size, idx.size * c)


def _worst_cond(blocks, idx) -> float:
    q = _quality_from_svals([_svals(b, idx) for b in blocks], [b.shape[2] for b in blocks], 0, 0)
    return q.worst_cond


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
    blocks = _check_blocks(blocks)
    n = blocks[0].shape[0]
    if not (1 <= int(count) <= n):
        raise SelectionError(f"count: expected 1..{n} (candidate points), found {count}")
    if int(n_sets) < 1:
        raise SelectionError(f"n_sets: expected >= 1, found {n_sets}")
    ks = [b.shape[2] for b in blocks]
    cond = np.empty((int(n_sets), len(blocks)))
    for i in range(int(n_sets)):
        idx = rng.choice(n, size=int(count), replace=False)
        cond[i] = _quality_from_svals([_svals(b, idx) for b in blocks], ks, 0, 0).cond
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


def _axial_coordinate(xyz, axis_direction) -> np.ndarray:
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


# --------------------------------------------------------------------------- small-matrix kernels
def _logdet_spd(a: np.ndarray) -> np.ndarray:
    """log det of a stack (n, c, c) of SPD matrices with det >= 1 in exact arithmetic."""
    c = a.shape[-1]
    if c == 1:
        det = a[:, 0, 0]
    elif c == 2:
        det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    else:
        sign, ld = np.linalg.slogdet(a)
        return np.where(sign > 0, ld, -np.inf)
    return np.log(np.maximum(det, np.finfo(float).tiny))


def _logdet_floor(a: np.ndarray, floor: float) -> np.ndarray:
    """Sum of log(max(eigenvalue, floor)) of a stack (n, c, c) of symmetric PSD matrices."""
    c = a.shape[-1]
    if c == 1:
        lam = a[:, 0, :1]
    elif c == 2:
        p, q, r = a[:, 0, 0], 0.5 * (a[:, 0, 1] + a[:, 1, 0]), a[:, 1, 1]
        big = 0.5 * (p + r) + np.hypot(0.5 * (p - r), q)
        det = p * r - q * q
        small = np.where(big > 0, det / np.where(big > 0, big, 1.0), 0.0)
        lam = np.stack([big, small], axis=1)
    elif c == 0:
        return np.zeros(a.shape[0])
    else:
        lam = np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, 1, 2)))
    return np.sum(np.log(np.maximum(lam, floor)), axis=1)


# --------------------------------------------------------------------------- D-optimal engine
def _svd_full(rows: np.ndarray):
    """Full SVD of the selected rows: the divide-and-conquer driver, gesvd if it fails."""
    try:
        return scipy.linalg.svd(rows, full_matrices=True, lapack_driver="gesdd", check_finite=False)
    except np.linalg.LinAlgError:  # pragma: no cover - rare gesdd convergence failure
        return scipy.linalg.svd(rows, full_matrices=True, lapack_driver="gesvd", check_finite=False)


class _Model:
    """Per-model scoring context for the greedy D-optimal step.

    The scores come from the selected rows ``S`` (r x k) through an SVD per step (cheap next
    to scoring the candidates).  For the fast step each candidate ``i`` also carries a
    ``c x c`` *state* ``G_i`` from which its gain follows in O(c^3):

    - ``"gram"`` phase: ``G_i = B_i (I - Q Q^T) B_i^T``, the Gram of the block's residual
      orthogonal to the selected row space ``Q``; gain ``sum log max(eig(G_i), floor)``.
    - ``"full"`` phase: ``G_i = B_i M^{-1} B_i^T`` with ``M = S^T S``; gain
      ``log det(I + G_i)``.

    Adding a point changes either by a rank-``c`` downdate ``G_i -= (B_i U)(B_i U)^T``: in the
    gram phase ``U`` is an orthonormal basis of the point's new directions, in the full phase
    ``U = M^{-1} B_p^T L^{-T}`` with ``L L^T = I + B_p M^{-1} B_p^T`` (Sherman-Morrison-
    Woodbury).  The downdates are collected as columns ``dcols`` (tagged with the step in
    ``dsteps``) and applied to a candidate only when it is scored: one
    ``(c x k) @ (k x c s)`` product for ``s`` pending steps instead of an ``r``-column
    projection.  A state whose downdates may have cancelled more than ``_CANCEL`` of its size
    is recomputed from the rows, so scores stay accurate to about ``1e-12``.
    """

    def __init__(self, blk: np.ndarray):
        self.blk = blk
        self.n, self.c, self.k = blk.shape
        self.flat = blk.reshape(self.n * self.c, self.k)
        scale2 = 0.0
        for lo in range(0, self.n, _CHUNK):
            f = self.flat[lo * self.c : (lo + _CHUNK) * self.c]
            scale2 = max(scale2, float(np.max(np.einsum("ij,ij->i", f, f))))
        self.floor = _FLOOR_REL * max(scale2, np.finfo(float).tiny)
        self.rows = np.zeros((0, self.k))
        self.state = None
        self.ref = None
        self.dcols = np.zeros((self.k, 0))
        self.dsteps = np.zeros(0, dtype=np.int64)
        self.refresh()

    def add(self, i: int, step: int = 0) -> bool:
        """Select point ``i`` (the ``step``-th); False when the states must be rebuilt."""
        old_phase, old_q, old_a, old_rank = self.phase, self.q, self.a, self.rank
        bp = self.blk[i]
        self.rows = np.vstack([self.rows, bp])
        self.refresh()
        if self.state is None or old_phase != self.phase or self.phase == "straddle":
            return False
        if self.phase == "gram":
            inc = self.rank - old_rank
            if inc == 0:
                return True
            x = bp.T.copy()
            for _ in range(2):  # project out the old row space, twice for orthogonality
                x -= old_q @ (old_q.T @ x)
            u = np.linalg.svd(x, full_matrices=False)[0][:, :inc]
            # The new directions must lie in the new row space (rank decided on all rows).
            if inc > self.c or np.max(np.abs(u - self.q @ (self.q.T @ u))) > 1e-8:
                return False
        else:
            y = bp @ old_a
            s = y @ y.T
            s[np.diag_indices_from(s)] += 1.0
            low = np.linalg.cholesky(s)
            u = scipy.linalg.solve_triangular(low, y @ old_a.T, lower=True).T
        self.dcols = np.hstack([self.dcols, u])
        self.dsteps = np.concatenate([self.dsteps, np.full(u.shape[1], step, dtype=np.int64)])
        return True

    def refresh(self) -> None:
        k = self.k
        if self.rows.shape[0] == 0:
            self.rank, self.phase = 0, "gram"
            self.q = np.zeros((k, 0))
            self.vperp = np.eye(k)
            self.a = np.zeros((k, 0))
            return
        _, s, vt = _svd_full(self.rows)
        rank = int(np.sum(s > _RANK_RTOL * s[0])) if s[0] > 0 else 0
        self.rank = rank
        d = k - rank
        self.q = vt[:rank].T
        self.vperp = vt[rank:].T
        self.phase = "full" if d == 0 else ("gram" if d >= self.c else "straddle")
        # Columns that whiten the selected information on its range: B @ a gives
        # B M^+ B^T = (B a)(B a)^T with M = S^T S, without forming M.
        self.a = vt[:rank].T / s[:rank]

    # ----------------------------------------------------------------- exact scores
    def gains(self, idx: np.ndarray | None) -> np.ndarray:
        """Increase of this model's log (pseudo-)determinant for candidates ``idx`` (all: None)."""
        if idx is None:
            out = np.empty(self.n)
            for lo in range(0, self.n, _CHUNK):
                hi = min(lo + _CHUNK, self.n)
                out[lo:hi] = self._gains(self.blk[lo:hi])
            return out
        if idx.size <= _CHUNK:
            return self._gains(self.blk[idx])
        return np.concatenate(
            [self._gains(self.blk[idx[lo : lo + _CHUNK]]) for lo in range(0, idx.size, _CHUNK)]
        )

    def _direct(self, b: np.ndarray) -> np.ndarray:
        """States ``G`` of blocks ``b`` (m, c, k) computed from the rows (gram or full)."""
        m, c, k = b.shape
        flat = b.reshape(m * c, k)
        if self.phase == "gram":
            d = self.vperp.shape[1]
            if self.rank == 0:
                r = flat
            elif d <= 2 * self.rank:
                r = flat @ self.vperp
            else:
                r = flat - (flat @ self.q) @ self.q.T
        else:
            r = flat @ self.a
        return _grams(r.reshape(m, c, -1))

    def _gain_of(self, g: np.ndarray) -> np.ndarray:
        if self.phase == "gram":
            # Volume added to the selected rows: det of the Gram of the block's residual
            # orthogonal to the selected row space (QR column pivoting's criterion).
            return _logdet_floor(g, self.floor)
        h = g.copy()
        h[:, np.arange(self.c), np.arange(self.c)] += 1.0
        return _logdet_spd(h)

    def _gains(self, b: np.ndarray) -> np.ndarray:
        m, c, k = b.shape
        if self.phase != "straddle":
            return self._gain_of(self._direct(b))
        # Straddle: the block completes the rank.  With B1 on the selected range and B2 on
        # its complement (d < c columns), det(M + B^T B) / pdet(M) = det(W) det(B2^T W^-1 B2),
        # W = I + B M^+ B^T (Schur complement in the basis [range, complement]).
        flat = b.reshape(m * c, k)
        y = (flat @ self.a).reshape(m, c, -1)
        w = np.einsum("ncx,ndx->ncd", y, y)
        w[:, np.arange(c), np.arange(c)] += 1.0
        b2 = (flat @ self.vperp).reshape(m, c, -1)
        g = np.einsum("ncx,ncy->nxy", b2, np.linalg.solve(w, b2))
        return _logdet_spd(w) + _logdet_floor(g, self.floor)

    # ----------------------------------------------------------------- downdated states
    def rebuild(self) -> np.ndarray:
        """Recompute every candidate's state from the rows; returns all gains."""
        self.dcols = np.zeros((self.k, 0))
        self.dsteps = np.zeros(0, dtype=np.int64)
        if self.phase == "straddle":
            self.state = self.ref = None
            return self.gains(None)
        if self.state is None:
            self.state = np.empty((self.n, self.c, self.c))
            self.ref = np.empty(self.n)
        out = np.empty(self.n)
        for lo in range(0, self.n, _CHUNK):
            hi = min(lo + _CHUNK, self.n)
            g = self._direct(self.blk[lo:hi])
            self.state[lo:hi] = g
            self.ref[lo:hi] = np.trace(g, axis1=1, axis2=2)
            out[lo:hi] = self._gain_of(g)
        return out

    def scores(self, idx, asof: np.ndarray) -> np.ndarray:
        """Exact gains of candidates ``idx`` (a slice or sorted indices) whose states are
        current up to step ``asof`` (per candidate); brings the states up to date."""
        if self.state is None:
            if isinstance(idx, slice):
                idx = np.arange(self.n)[idx]
            return self.gains(idx)
        g = self.state[idx]
        b = self.blk[idx]
        if self.dsteps.size and asof.size:
            sel = self.dsteps > asof.min()
            if np.any(sel):
                y = b.reshape(-1, self.k) @ self.dcols[:, sel]
                y = y.reshape(g.shape[0], self.c, -1)
                pending = self.dsteps[sel][None, :] > asof[:, None]
                if not pending.all():
                    y *= pending[:, None, :]
                g -= _grams(y)
        tr = np.trace(g, axis1=1, axis2=2)
        ref = self.ref[idx]
        if self.phase == "gram":
            # Downdating cancels: recompute when the smallest eigenvalue fell far below the
            # size the state had when last computed from the rows.
            lam = _small_eig(g)
            redo = lam < _CANCEL * ref
        else:
            redo = ref > (1.0 + tr) / _CANCEL
        if np.any(redo):
            w = np.flatnonzero(redo)
            g[w] = self._direct(b[w])
            ref = ref.copy()
            ref[w] = np.trace(g[w], axis1=1, axis2=2)
            self.ref[idx] = ref
        self.state[idx] = g
        return self._gain_of(g)


def _grams(y: np.ndarray) -> np.ndarray:
    """``y_i y_i^T`` for a stack ``y`` (n, c, w): one row-dot product per entry pair (several
    times faster than a 3-operand einsum for the small ``c`` here)."""
    n, c, _ = y.shape
    g = np.empty((n, c, c))
    for a in range(c):
        for b in range(a + 1):
            g[:, a, b] = np.einsum("ij,ij->i", y[:, a], y[:, b])
            if b != a:
                g[:, b, a] = g[:, a, b]
    return g


def _small_eig(g: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of each symmetric c x c matrix in a stack (n, c, c)."""
    c = g.shape[-1]
    if c == 1:
        return g[:, 0, 0]
    if c == 2:
        p, q, r = g[:, 0, 0], 0.5 * (g[:, 0, 1] + g[:, 1, 0]), g[:, 1, 1]
        return 0.5 * (p + r) - np.hypot(0.5 * (p - r), q)
    return np.linalg.eigvalsh(0.5 * (g + np.swapaxes(g, 1, 2)))[:, 0]


def _dopt_order(
    blocks, count, forced_idx, max_cond=None, min_count=1, lazy=True
) -> tuple[np.ndarray, str]:
    """Greedy D-optimal order.

    ``lazy=False`` re-scores every candidate from the selected rows at every step (the
    reference).  ``lazy=True`` keeps downdated per-candidate states (see :class:`_Model`) and
    re-scores only candidates whose stale score (an upper bound: every model's gain can only
    shrink while its phase holds) could beat the best current one; the choice is the same up
    to rounding ties.
    """
    models = [_Model(b) for b in blocks]
    n = blocks[0].shape[0]
    chosen: list[int] = []
    taken = np.zeros(n, dtype=bool)
    # Step up to which each candidate's states (and its entry in `bound`) are exact.
    asof = np.zeros(n, dtype=np.int64)
    rebuild = [True] * len(models)

    def add(i):
        chosen.append(int(i))
        taken[i] = True
        for j, m in enumerate(models):
            if not m.add(int(i), len(chosen)):
                rebuild[j] = True

    for i in forced_idx:
        add(i)

    def target_met() -> bool:
        if max_cond is None or len(chosen) < min_count:
            return False
        if any(m.rank < m.k for m in models):
            return False
        return _worst_cond(blocks, np.array(chosen)) <= max_cond

    def score_all() -> np.ndarray:
        t = len(chosen)
        total = np.zeros(n)
        for j, m in enumerate(models):
            if rebuild[j]:
                total += m.rebuild()
                rebuild[j] = False
                continue
            for lo in range(0, n, _CHUNK):
                sl = slice(lo, min(lo + _CHUNK, n))
                total[sl] += m.scores(sl, asof[sl])
            m.dcols = np.zeros((m.k, 0))
            m.dsteps = np.zeros(0, dtype=np.int64)
        asof[:] = t
        return total

    bound = None
    while True:
        if max_cond is None and len(chosen) >= count:
            return np.array(chosen, dtype=np.int64), "count"
        if target_met():
            return np.array(chosen, dtype=np.int64), "max_cond"
        if len(chosen) >= count or taken.all():
            break
        t = len(chosen)
        if not lazy:
            bound = sum(m.gains(None) for m in models)
            asof[:] = t
        elif bound is None or any(rebuild) or any(m.phase == "straddle" for m in models):
            bound = score_all()
        bound[taken] = -np.inf
        # Re-score the best stale bounds in batches that double within a step: when the
        # bounds are tight (many near-equal candidates, e.g. random shapes) a step then costs
        # at most about two full scorings in a few calls instead of thousands of small ones.
        batch = _LAZY_BATCH
        while True:
            i = int(np.argmax(bound))
            if taken[i]:
                # Every remaining score is -inf: take the first remaining candidate.
                i = int(np.flatnonzero(~taken)[0])
                break
            if asof[i] == t:
                break
            stale = np.flatnonzero((asof < t) & ~taken)
            pending = max(m.dcols.shape[1] for m in models)
            if 2 * batch >= stale.size or pending > _MAX_PENDING * blocks[0].shape[1]:
                # Most candidates are stale, or the downdates pending for the stalest make a
                # batch as dear as a pass: one streaming pass over all of them.
                bound = score_all()
                bound[taken] = -np.inf
                continue
            top = np.sort(stale[np.argpartition(-bound[stale], batch - 1)[:batch]])
            bound[top] = sum(m.scores(top, asof[top]) for m in models)
            asof[top] = t
            batch *= 2
        add(i)
        bound[i] = -np.inf
    # Ran out of candidates or reached max_count without meeting max_cond.
    return np.array(chosen, dtype=np.int64), "exhausted"


# --------------------------------------------------------------------------- EfI and QR
def _efi_order(blocks, count, forced_idx, fraction) -> np.ndarray:
    n, c = blocks[0].shape[:2]
    alive = np.ones(n, dtype=bool)
    forced = np.zeros(n, dtype=bool)
    forced[forced_idx] = True
    removed: list[np.ndarray] = []
    loss = np.zeros(n)
    while True:
        idx = np.flatnonzero(alive)
        loss = np.zeros(idx.size)
        for blk in blocks:
            x = blk[idx].reshape(-1, blk.shape[2])
            # Orthonormal basis of the range from QR, made rank-revealing by the SVD of R.
            qx, rx = np.linalg.qr(x)
            ur, s, _ = np.linalg.svd(rx)
            keep = s > _RANK_RTOL * s[0] if s.size and s[0] > 0 else np.zeros(s.size, bool)
            u = qx @ ur[:, keep]
            ub = u.reshape(idx.size, c, -1)
            h = -np.einsum("ncx,ndx->ncd", ub, ub)
            h[:, np.arange(c), np.arange(c)] += 1.0
            # Removing the block multiplies det(M) by det(I - U_b U_b^T).
            loss -= _logdet_floor(h, _FLOOR_REL)
        loss[forced[idx]] = np.inf
        surplus = idx.size - count
        if surplus <= 0:
            break
        n_remove = min(surplus, max(1, int(fraction * surplus)))
        out = idx[np.argsort(loss, kind="stable")[:n_remove]]
        removed.append(out)
        alive[out] = False
    survivors = idx[np.argsort(-loss, kind="stable")]
    survivors = np.concatenate(
        [np.asarray(forced_idx, dtype=np.int64), survivors[~forced[survivors]]]
    )
    tail = [r[::-1] for r in removed[::-1]]
    return np.concatenate([survivors] + tail) if tail else survivors


def _qr_order(blocks, count, forced_idx) -> np.ndarray:
    n, c = blocks[0].shape[:2]
    # Columns are candidate rows, each stacked over the models.
    x = np.vstack([b.reshape(n * c, b.shape[2]).T for b in blocks])
    order = [int(i) for i in forced_idx]
    if order:
        f = x[:, (np.asarray(order)[:, None] * c + np.arange(c)).ravel()]
        uf, sf, _ = np.linalg.svd(f, full_matrices=False)
        uf = uf[:, sf > _RANK_RTOL * sf[0]] if sf[0] > 0 else uf[:, :0]
        for _ in range(2):
            x = x - uf @ (uf.T @ x)
    taken = np.zeros(n, dtype=bool)
    taken[order] = True
    while len(order) < count and not taken.all():
        pts = np.flatnonzero(~taken)
        cols = (pts[:, None] * c + np.arange(c)).ravel()
        r, piv = scipy.linalg.qr(x[:, cols], mode="r", pivoting=True)
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > _RANK_RTOL * diag[0])) if diag.size and diag[0] > 0 else 0
        before = len(order)
        for p in pts[piv[: max(rank, 1)] // c]:
            if not taken[p]:
                taken[p] = True
                order.append(int(p))
                if len(order) >= count:
                    break
        if len(order) == before:
            break
    return np.array(order, dtype=np.int64)


# --------------------------------------------------------------------------- condition refinement
def _worst_cond_stacked(stacks) -> np.ndarray:
    """Worst per-model condition number of each of P candidate fit matrices."""
    worst = None
    for st in stacks:
        s = np.linalg.svd(st, compute_uv=False)
        k = st.shape[2]
        smin = s[:, k - 1]
        c = np.where(smin > _RANK_RTOL * s[:, 0], s[:, 0] / np.where(smin > 0, smin, 1.0), np.inf)
        worst = c if worst is None else np.maximum(worst, c)
    return worst


def _refine_pool(blocks, size) -> np.ndarray:
    n, c = blocks[0].shape[:2]
    if n <= size:
        return np.arange(n)
    # Highest leverage (summed over models and components): the most informative points.
    lev = np.zeros(n)
    for b in blocks:
        q, _ = np.linalg.qr(b.reshape(n * c, b.shape[2]))
        lev += np.einsum("ij,ij->i", q, q).reshape(n, c).sum(axis=1)
    return np.sort(np.argpartition(-lev, size - 1)[:size])


def _refine_cost(blocks, m, pool) -> float:
    c = blocks[0].shape[1]
    return float(sum(m * pool * (m * c) * b.shape[2] ** 2 for b in blocks))


def _refine_cond(blocks, order, n_fixed, pool, max_passes=5) -> np.ndarray:
    """Point exchange lowering the worst condition number (positions >= n_fixed only).

    D-optimal designs repeat their support points (neighbouring grids at each antinode), which
    maximizes the determinant but not the condition number the fit cares about.  Each pass
    tries, for every free position, every pool candidate in its place and keeps the best swap.
    """
    order = order.copy()
    cur = _worst_cond(blocks, order)
    for _ in range(max_passes):
        improved = False
        for p in range(n_fixed, order.size):
            cand = np.setdiff1d(pool, order)
            if cand.size == 0:
                return order
            stacks = []
            for b in blocks:
                st = np.repeat(b[order][None], cand.size, axis=0)
                st[:, p] = b[cand]
                stacks.append(st.reshape(cand.size, -1, b.shape[2]))
            w = _worst_cond_stacked(stacks)
            j = int(np.argmin(w))
            if w[j] < cur * (1 - 1e-9):
                order[p], cur, improved = cand[j], float(w[j]), True
        if not improved:
            break
    return order


# --------------------------------------------------------------------------- public entry point
def select_points(
    blocks,
    point_ids,
    *,
    method: str = "dopt",
    count: int | None = None,
    max_cond: float | None = None,
    max_count: int | None = None,
    forced: Sequence[int] = (),
    xyz=None,
    axis_direction=None,
    model_names: Sequence[str] | None = None,
    efi_fraction: float = 0.1,
    lazy: bool = True,
    refine: bool | str = "auto",
    refine_pool: int = 256,
) -> SelectionResult:
    """Choose fit gridpoints shared by all models.

    Parameters
    ----------
    blocks : list of (n_points, n_comp, k_j) float64
        Per-model mode shapes at the candidate points (see :func:`candidate_blocks`).
    point_ids : (n_points,) int
        Candidate point ids, one per block row.
    method : {"dopt", "efi", "qr"}
    count : int, optional
        Number of points.  Default (with no ``max_cond``): ``ceil(ceil(1.5 k) / n_comp)``,
        i.e. at least 1.5 k rows, with ``k`` the largest mode count.
    max_cond : float, optional
        Instead of a count: the fewest points (never fewer rows than modes) whose worst
        per-model condition number is <= ``max_cond``.
    max_count : int, optional
        Upper bound on the points tried with ``max_cond`` (default: all candidates).
    forced : sequence of int
        Point ids always selected; selection continues from them.
    xyz : (n_points, 3) float64, optional
        Basic coordinates of the candidates: the evenly spaced comparison then spaces points
        along the vehicle axis instead of along the sorted id list.
    axis_direction : (3,) float64, optional
        Vehicle axis for that comparison (default: principal direction of ``xyz``).
    model_names : sequence of str, optional
        For messages and :meth:`SelectionResult.summary` (default ``model0``, ...).
    efi_fraction : float
        EfI: fraction of the surplus points removed per elimination pass (0 < f <= 1).
    lazy : bool
        D-optimal: lazy evaluation of the exact scores (same choice as full re-scoring each
        step up to rounding ties; much faster on large candidate sets).
    refine : bool or "auto"
        After the method's choice, exchange non-forced points for others that lower the worst
        condition number (D-optimal and EfI sets cluster at antinodes, which is good for the
        determinant but not for the condition number).  ``"auto"``: only when one exchange
        pass is cheap (estimated 1e9 flops or less: a few seconds); ``True``: always (at
        most 5 passes); ``False``: never.
    refine_pool : int
        Candidates tried in exchanges: all when there are at most this many, else the ones
        with the highest leverage.

    Returns
    -------
    SelectionResult

    Raises
    ------
    SelectionError
        Inconsistent arguments, fewer rows than modes (requested or attainable), forced ids
        that are not candidates, or a condition target not met.
    """
    blocks = _check_blocks(blocks)
    n, c = blocks[0].shape[:2]
    ks = [b.shape[2] for b in blocks]
    k = max(ks)
    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    if pids.size != n:
        raise SelectionError(f"point_ids: expected {n} ids (block rows), found {pids.size}")
    if np.unique(pids).size != n:
        raise SelectionError("point_ids: candidate ids must be distinct")
    if method not in METHODS:
        raise SelectionError(f"method: expected one of {METHODS}, found {method!r}")
    names = (
        tuple(model_names)
        if model_names is not None
        else tuple(f"model{j}" for j in range(len(blocks)))
    )
    if len(names) != len(blocks):
        raise SelectionError(f"model_names: expected {len(blocks)} names, found {len(names)}")
    if count is not None and max_cond is not None:
        raise SelectionError("count and max_cond: give one of them, not both")
    if not (0 < efi_fraction <= 1):
        raise SelectionError(f"efi_fraction: expected 0 < f <= 1, found {efi_fraction}")
    min_count = math.ceil(k / c)
    if n < min_count:
        raise SelectionError(
            f"candidates: {n} points x {c} components = {n * c} rows, fewer than the "
            f"{k} modes of the largest model; the fit needs at least {min_count} points"
        )
    pos = {int(p): i for i, p in enumerate(pids.tolist())}
    forced_ids = np.asarray(list(forced), dtype=np.int64).reshape(-1)
    bad = [int(p) for p in forced_ids if int(p) not in pos]
    if bad:
        raise SelectionError(f"forced: point(s) not among the candidates: {bad[:8]}")
    if np.unique(forced_ids).size != forced_ids.size:
        raise SelectionError(f"forced: repeated point ids in {forced_ids.tolist()}")
    forced_idx = np.array([pos[int(p)] for p in forced_ids], dtype=np.int64)

    if max_cond is None:
        if count is None:
            count = math.ceil(math.ceil(1.5 * k) / c)
        count = int(count)
        if count * c < k:
            raise SelectionError(
                f"count: {count} points x {c} components = {count * c} rows, fewer than the "
                f"{k} modes of the largest model; use at least {min_count} points"
            )
        if count > n:
            raise SelectionError(f"count: {count} points requested, only {n} candidates")
        if forced_idx.size > count:
            raise SelectionError(
                f"forced: {forced_idx.size} forced points exceed the count of {count}"
            )
        limit = count
    else:
        if not (np.isfinite(max_cond) and max_cond >= 1):
            raise SelectionError(f"max_cond: expected a finite number >= 1, found {max_cond}")
        limit = n if max_count is None else int(max_count)
        if not (min_count <= limit <= n):
            raise SelectionError(f"max_count: expected {min_count}..{n}, found {max_count}")

    if method == "dopt":
        order, stop = _dopt_order(
            blocks, limit, forced_idx, max_cond=max_cond, min_count=min_count, lazy=lazy
        )
    else:
        full = (
            _efi_order(blocks, limit if max_cond is None else min_count, forced_idx, efi_fraction)
            if method == "efi"
            else _qr_order(blocks, limit, forced_idx)
        )
        stop = "count" if max_cond is None else "exhausted"
        order = full[:limit]
        if max_cond is not None:
            for m in range(max(min_count, forced_idx.size), min(limit, full.size) + 1):
                if _worst_cond(blocks, full[:m]) <= max_cond:
                    order, stop = full[:m], "max_cond"
                    break
    if stop == "exhausted":
        if max_cond is not None:
            best = _worst_cond(blocks, order) if order.size else np.inf
            raise SelectionError(
                f"max_cond: no selection of up to {limit} points reaches a worst condition "
                f"number <= {max_cond:g} (method {method}; {order.size} points give "
                f"{best:.3g}; all {n} candidates give {_worst_cond(blocks, np.arange(n)):.3g})"
            )
        raise SelectionError(
            f"method {method}: only {order.size} of {limit} points could be chosen"
        )

    greedy_quality = fit_quality(blocks, order)
    refined = False
    if refine not in (True, False, "auto"):
        raise SelectionError(f"refine: expected True, False or 'auto', found {refine!r}")
    if refine is not False and order.size > forced_idx.size:
        pool_size = min(n, int(refine_pool))
        if refine is True or _refine_cost(blocks, order.size, pool_size) <= 1e9:
            pool = _refine_pool(blocks, pool_size)
            order = _refine_cond(blocks, order, forced_idx.size, pool)
            refined = True

    m = order.size
    coord = None if xyz is None else _axial_coordinate(xyz, axis_direction)
    if coord is not None and coord.size != n:
        raise SelectionError(f"xyz: expected {n} rows (candidates), found {coord.size}")
    even = evenly_spaced(n, m, coord)
    return SelectionResult(
        point_ids=frozen(pids[order]),
        index=frozen(order),
        method=method,
        stop=stop,
        refined=refined,
        forced=frozen(forced_ids),
        model_names=names,
        chosen=fit_quality(blocks, order),
        before_refinement=greedy_quality,
        all_candidates=fit_quality(blocks, np.arange(n)),
        evenly_spaced=fit_quality(blocks, even),
        evenly_spaced_ids=frozen(pids[even]),
    )
