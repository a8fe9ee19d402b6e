"""Kammer's Effective Independence: backward elimination from all candidates.

Removes the points whose removal loses least ``log det`` (``-log det(I - U_b U_b^T)`` with
``U`` the orthonormal left singular vectors; for one row per point this is the classic
leverage ordering), a fraction of the surplus per pass, one point at a time near the end.
Trusting kernel (see :func:`lsqi_prep.gridpoints.select.select_points`).
"""

from __future__ import annotations

import numpy as np

from .linalg import FLOOR_REL, RANK_RTOL, logdet_floor


def efi_order(blocks, count, forced_idx, fraction) -> np.ndarray:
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
            keep = s > RANK_RTOL * s[0] if s.size and s[0] > 0 else np.zeros(s.size, bool)
            u = qx @ ur[:, keep]
            ub = u.reshape(idx.size, c, -1)
            h = -np.einsum("ncx,ndx->ncd", ub, ub)
            h[:, np.arange(c), np.arange(c)] += 1.0
            # Removing the block multiplies det(M) by det(I - U_b U_b^T).
            loss -= logdet_floor(h, FLOOR_REL)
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
