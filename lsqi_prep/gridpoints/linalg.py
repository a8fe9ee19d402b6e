"""Small dense kernels of the selection engines: singular values of fit matrices without
normal equations, log determinants of stacks of tiny SPD matrices, and the tolerances.

Trusting kernels: arguments are checked by :func:`lsqi_prep.gridpoints.select.select_points`.
"""

from __future__ import annotations

import numpy as np

# MATH.md fails it above 1e8).
RANK_RTOL = 1e-10
# Eigenvalue floor (relative to the largest squared row norm) for volume gains of rank-deficient
# blocks: each missing direction costs log(1e-24) ~ -55, far below any real volume change.
FLOOR_REL = 1e-24
_LAZY_BATCH = 32
CHUNK = 8192
# Fit figures of more rows than this use the Gram path of svals_tall (guarded by condition).
_GRAM_ROWS = 50_000
_GRAM_MAX_COND = 1e3


def svals(blk: np.ndarray, idx: np.ndarray) -> np.ndarray:
    n, c, k = blk.shape
    if idx.size == n and idx.size > 0 and np.array_equal(idx, np.arange(n)):
        x = blk.reshape(n * c, k)  # every candidate in order: a view, no copy
    else:
        x = blk[idx].reshape(-1, k)
    if x.shape[0] == 0:
        return np.zeros(0)
    if x.shape[0] > _GRAM_ROWS and x.shape[0] > 2 * k:
        return svals_tall(x)
    if x.shape[0] > 2 * x.shape[1]:
        # Tall: singular values of the triangular factor (QR is backward stable; no A^T A).
        x = np.linalg.qr(x, mode="r")
    return _svdvals(x)


def _svdvals(x: np.ndarray) -> np.ndarray:
    # numpy's driver is gesdd, as scipy's svdvals; scipy.linalg is not imported for it (a
    # fifth of a second of a build's start-up with the manifest's points).
    return np.linalg.svd(x, compute_uv=False)


def svals_tall(x: np.ndarray) -> np.ndarray:
    """Singular values of a very tall ``x`` without copying it.

    From the k x k Gram ``x^T x`` when that is well conditioned (relative error of the
    smallest singular value about ``eps * cond^2 / 2 <= 1e-10``), else from the triangular
    factor of a QR done in row chunks (TSQR: backward stable, one chunk copied at a time).
    """
    k = x.shape[1]
    import scipy.linalg  # here: only figures of very tall matrices need it

    lam = scipy.linalg.eigvalsh(x.T @ x, check_finite=False)[::-1]
    if lam[0] > 0 and lam[-1] > _GRAM_MAX_COND**-2 * lam[0]:
        return np.sqrt(lam)
    step = max(CHUNK, 4 * k)
    r = np.zeros((0, k))
    for lo in range(0, x.shape[0], step):
        r = np.linalg.qr(np.vstack([r, x[lo : lo + step]]), mode="r")
    return _svdvals(r)


def logdet_spd(a: np.ndarray) -> np.ndarray:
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


def logdet_floor(a: np.ndarray, floor: float) -> np.ndarray:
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
def svd_full(rows: np.ndarray):
    """Full SVD of the selected rows: the divide-and-conquer driver, gesvd if it fails."""
    import scipy.linalg  # here: only a selection needs it

    try:
        return scipy.linalg.svd(rows, full_matrices=True, lapack_driver="gesdd", check_finite=False)
    except np.linalg.LinAlgError:  # pragma: no cover - rare gesdd convergence failure
        return scipy.linalg.svd(rows, full_matrices=True, lapack_driver="gesvd", check_finite=False)
