"""QR column pivoting (``scipy.linalg.qr(..., pivoting=True)``) on the stacked ``S_j^T`` of all
models; a point enters when the first of its rows is pivoted.  After the pivots run out of rank
the pivoting restarts on the remaining candidates.  Trusting kernel (see
:func:`lsqi_prep.gridpoints.select.select_points`).
"""

from __future__ import annotations

import numpy as np

from .linalg import RANK_RTOL


def qr_order(blocks, count, forced_idx) -> np.ndarray:
    import scipy.linalg  # here: only a selection needs it (see gsvd._gsvd)

    n, c = blocks[0].shape[:2]
    # Columns are candidate rows, each stacked over the models.
    x = np.vstack([b.reshape(n * c, b.shape[2]).T for b in blocks])
    order = [int(i) for i in forced_idx]
    if order:
        f = x[:, (np.asarray(order)[:, None] * c + np.arange(c)).ravel()]
        uf, sf, _ = np.linalg.svd(f, full_matrices=False)
        uf = uf[:, sf > RANK_RTOL * sf[0]] if sf[0] > 0 else uf[:, :0]
        for _ in range(2):
            x = x - uf @ (uf.T @ x)
    taken = np.zeros(n, dtype=bool)
    taken[order] = True
    while len(order) < count and not taken.all():
        pts = np.flatnonzero(~taken)
        cols = (pts[:, None] * c + np.arange(c)).ravel()
        r, piv = scipy.linalg.qr(x[:, cols], mode="r", pivoting=True)
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > RANK_RTOL * diag[0])) if diag.size and diag[0] > 0 else 0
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
