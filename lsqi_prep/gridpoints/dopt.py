"""Greedy forward D-optimal selection (the default engine; see :mod:`lsqi_prep.gridpoints`).

Add the point that most increases ``sum_j log det(Phi_Sj^T Phi_Sj)``.  Until a model's
selected rows reach rank ``k_j`` its information matrix is singular; then the criterion is the
volume of the selected rows (the determinant of their Gram matrix ``Phi_S Phi_S^T``), whose
greedy maximization with one row per point is exactly QR column pivoting on ``S^T``.  Scores
are exact; the step uses lazy evaluation (each model's gain can only shrink as rows are added,
so a stale gain is an upper bound) with a full vectorized re-scoring whenever a model changes
phase.  Each candidate carries a c x c state per model that a pick changes by a rank-c
downdate, applied only when the candidate is re-scored (see ``_Model``).

Trusting kernel: arguments are checked by :func:`lsqi_prep.gridpoints.select.select_points`.
"""

from __future__ import annotations

import numpy as np

from .linalg import CHUNK, FLOOR_REL, RANK_RTOL, logdet_floor, logdet_spd, svd_full
from .quality import worst_cond

# Candidates scored per lazy-evaluation batch, and points per chunk of a full re-scoring.
_LAZY_BATCH = 32
# A downdated candidate state is recomputed from the rows once downdating may have cancelled
# more than this fraction of it (rounding error then at most ~1e-13 relative).
_CANCEL = 1e-3
# Steps of downdates kept pending before a streaming pass brings every candidate up to date.
_MAX_PENDING = 8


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
        for lo in range(0, self.n, CHUNK):
            f = self.flat[lo * self.c : (lo + CHUNK) * self.c]
            scale2 = max(scale2, float(np.max(np.einsum("ij,ij->i", f, f))))
        self.floor = FLOOR_REL * max(scale2, np.finfo(float).tiny)
        self.rows = np.zeros((0, self.k))
        # Full rank: a square factor F of the information (F^T F = S^T S), the smallest
        # singular value at the last SVD and a bound on the largest's square (see refresh).
        self.factor = None
        self.smin = self.smax2 = 0.0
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
        self.refresh(bp)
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
            s.flat[:: s.shape[0] + 1] += 1.0  # (np.diag_indices_from costs more than the rest)
            low = np.linalg.cholesky(s)
            # LAPACK's triangular solve itself: scipy.linalg.solve_triangular's checks cost
            # several times the solve of a c x c system.
            u = _lapack().dtrtrs(low, y @ old_a.T, lower=1)[0].T
        self.dcols = np.hstack([self.dcols, u])
        self.dsteps = np.concatenate([self.dsteps, np.full(u.shape[1], step, dtype=np.int64)])
        return True

    def refresh(self, bp: np.ndarray | None = None) -> None:
        """Rank, phase and bases of the selected rows, ``bp`` the rows just added.

        At full rank the rank is known to stay full while the smallest singular value at the
        last SVD (the smallest only grows as rows are added) exceeds ``RANK_RTOL`` times a
        bound on the largest (its square grows at most by the new rows' squared norm).  Then
        only ``a`` changes, and any ``a`` with ``a a^T = M^-1`` serves: ``R^-1`` from the QR
        of ``[F; bp]`` (a few times cheaper than the SVD of all the rows).  ``q`` is not used
        at full rank.
        """
        k = self.k
        if self.rows.shape[0] == 0:
            self.rank, self.phase = 0, "gram"
            self.q = np.zeros((k, 0))
            self.vperp = np.eye(k)
            self.a = np.zeros((k, 0))
            self.factor = None
            return
        if bp is not None and self.factor is not None:
            self.smax2 += float(np.einsum("ij,ij->", bp, bp))
            if self.smin > RANK_RTOL * np.sqrt(self.smax2):
                r = np.linalg.qr(np.vstack([self.factor, bp]), mode="r")
                a, info = _lapack().dtrtrs(r, np.eye(k))
                if info == 0:
                    self.factor, self.a = r, a
                    return
        _, s, vt = svd_full(self.rows)
        rank = int(np.sum(s > RANK_RTOL * s[0])) if s[0] > 0 else 0
        self.rank = rank
        d = k - rank
        self.q = vt[:rank].T
        self.vperp = vt[rank:].T
        self.phase = "full" if d == 0 else ("gram" if d >= self.c else "straddle")
        # Columns that whiten the selected information on its range: B @ a gives
        # B M^+ B^T = (B a)(B a)^T with M = S^T S, without forming M.
        self.a = vt[:rank].T / s[:rank]
        if self.phase == "full":
            self.factor = s[:, None] * vt
            self.smin, self.smax2 = float(s[-1]), float(s[0]) ** 2
        else:
            self.factor = None

    # ----------------------------------------------------------------- exact scores
    def gains(self, idx: np.ndarray | None) -> np.ndarray:
        """Increase of this model's log (pseudo-)determinant for candidates ``idx`` (all: None)."""
        if idx is None:
            out = np.empty(self.n)
            for lo in range(0, self.n, CHUNK):
                hi = min(lo + CHUNK, self.n)
                out[lo:hi] = self._gains(self.blk[lo:hi])
            return out
        if idx.size <= CHUNK:
            return self._gains(self.blk[idx])
        return np.concatenate(
            [self._gains(self.blk[idx[lo : lo + CHUNK]]) for lo in range(0, idx.size, CHUNK)]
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
            return logdet_floor(g, self.floor)
        return logdet_spd(g + np.eye(self.c))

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
        return logdet_spd(w) + logdet_floor(g, self.floor)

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
        for lo in range(0, self.n, CHUNK):
            hi = min(lo + CHUNK, self.n)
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


def _lapack():
    """scipy's LAPACK wrappers (imported here: a build with the manifest's points needs none
    of scipy)."""
    from scipy.linalg import lapack

    return lapack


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


def dopt_order(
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
        return worst_cond(blocks, np.array(chosen)) <= max_cond

    def score_all() -> np.ndarray:
        t = len(chosen)
        total = np.zeros(n)
        for j, m in enumerate(models):
            if rebuild[j]:
                total += m.rebuild()
                rebuild[j] = False
                continue
            for lo in range(0, n, CHUNK):
                sl = slice(lo, min(lo + CHUNK, n))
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
