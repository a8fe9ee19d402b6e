"""Point exchange lowering the worst condition number after a greedy selection.

The determinant criterion favours repeated support points (neighbouring grids at each
antinode), which the condition number of the fit does not reward.  Trusting kernel (see
:func:`lsqi_prep.gridpoints.select.select_points`).
"""

from __future__ import annotations

import numpy as np

from .linalg import RANK_RTOL
from .quality import worst_cond


def worst_cond_stacked(stacks) -> np.ndarray:
    """Worst per-model condition number of each of P candidate fit matrices."""
    worst = None
    for st in stacks:
        s = np.linalg.svd(st, compute_uv=False)
        k = st.shape[2]
        smin = s[:, k - 1]
        c = np.where(smin > RANK_RTOL * s[:, 0], s[:, 0] / np.where(smin > 0, smin, 1.0), np.inf)
        worst = c if worst is None else np.maximum(worst, c)
    return worst


def exchange_pool(blocks, size) -> np.ndarray:
    n, c = blocks[0].shape[:2]
    if n <= size:
        return np.arange(n)
    # Highest leverage (summed over models and components): the most informative points.
    lev = np.zeros(n)
    for b in blocks:
        q, _ = np.linalg.qr(b.reshape(n * c, b.shape[2]))
        lev += np.einsum("ij,ij->i", q, q).reshape(n, c).sum(axis=1)
    return np.sort(np.argpartition(-lev, size - 1)[:size])


def exchange_cost(blocks, m, pool) -> float:
    c = blocks[0].shape[1]
    return float(sum(m * pool * (m * c) * b.shape[2] ** 2 for b in blocks))


def exchange(blocks, order, n_fixed, pool, max_passes=5) -> np.ndarray:
    """Point exchange lowering the worst condition number (positions >= n_fixed only).

    D-optimal designs repeat their support points (neighbouring grids at each antinode), which
    maximizes the determinant but not the condition number the fit cares about.  Each pass
    tries, for every free position, every pool candidate in its place and keeps the best swap.
    """
    order = order.copy()
    cur = worst_cond(blocks, order)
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
            w = worst_cond_stacked(stacks)
            j = int(np.argmin(w))
            if w[j] < cur * (1 - 1e-9):
                order[p], cur, improved = cand[j], float(w[j]), True
        if not improved:
            break
    return order
