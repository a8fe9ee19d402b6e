"""Generalized SVD of a mode-shape matrix and a diagonal weight (MATH.md sections 3 and 5).

For ``A`` (m, k) of full column rank and ``B = diag(w)`` with ``w >= 0``, :func:`gsvd_factors`
returns ``U`` (m, k), ``c``, ``s`` (k,), ``X`` (k, k) nonsingular and ``V`` (k, k) orthogonal with

    U^T A X = diag(c),   V^T B X = diag(s),   c_i^2 + s_i^2 = 1,   U^T U = I,   V^T V = I.

Ordering convention
-------------------
Columns are ordered by non-increasing generalized singular value ``gamma_i = c_i / s_i``:

- first the ``r`` rigid columns (``w_j == 0``): ``s = 0``, ``c = 1``, ``gamma = inf``, in the
  order the rigid columns appear in ``A``;
- then the ``k - r`` elastic columns, ``gamma`` non-increasing, so ``c`` non-increasing and ``s``
  non-decreasing.  With ``w = ones`` the ``gamma_i`` are the singular values of ``A``, largest
  first, ``U`` holds its left singular vectors and ``X = V_svd diag(s)``.

Method
------
B is diagonal, so no general GSVD routine is needed (and scipy has none).  The rigid columns
``A_R`` get an orthonormal basis ``Q_R`` (Householder QR).  The elastic columns ``A_E`` are
projected onto the orthogonal complement of ``range(Q_R)`` twice (the second pass removes what
rounding left of the first), reordered by ascending weight, scaled by ``1/w_E`` and
decomposed, ``P A_E diag(1/w_E) = U_E Sigma W_E^T``.  Then with ``s = 1/sqrt(1 + sigma^2)``,
``c = sigma s``, the elastic columns of X are ``diag(1/w_E) W_E diag(s)`` in the elastic rows and
``-R_R^{-1} Q_R^T A_E`` times that in the rigid rows, which removes their rigid-range part.
``A^T A`` is never formed.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .arrays import frozen
from .errors import FactorArgumentError, NumericalError
from .findings import Finding

__all__ = [
    "PROBE_SEED",
    "THRESHOLDS",
    "THRESHOLD_SOURCES",
    "TABLE_NAMES",
    "FactorChecks",
    "Finding",
    "GsvdFactors",
    "factor_checks",
    "gsvd_factors",
    "threshold_values",
]

_EPS = float(np.finfo(np.float64).eps)

#: Acceptance thresholds of MATH.md section 5, by name.  Read-only; to override, pass a mapping
#: with some of these keys to :meth:`FactorChecks.findings` (e.g. from a ``check`` command).
THRESHOLDS: Mapping[str, float] = MappingProxyType(
    {
        "tau_factor": 100.0,  # tau = tau_factor * max(m, k) * eps
        "orthonormality_tau": 1.0,  # ||U^T U - I||_F, ||V^T V - I||_F <= this * tau
        "unit_circle_eps": 10.0,  # max |c^2 + s^2 - 1| <= this * eps
        "residual_tau": 1.0,  # ||U^T A X - C||_F / (||A|| ||X||), same for B, <= this * tau
        "cond_a_warn": 1e3,  # cond(A) above: the fit cannot separate modes
        "cond_a_fail": 1e8,  # cond(A) above: refuse
        "cond_x_warn": 4e7,  # cond(X) above: warn
        "mass_normalization": 1e-4,  # |m_gen - 1| <= this (used by the mode-set checks)
        "rigid_frequency_ratio": 1e-3,  # rigid if f < this * first elastic frequency
    }
)

#: Where each threshold comes from.
THRESHOLD_SOURCES: Mapping[str, str] = MappingProxyType(
    {
        "tau_factor": "MATH.md section 5: tau = 100 * max(m, k) * eps",
        "orthonormality_tau": "MATH.md section 5: ||U^T U - I||_F (and V) <= tau",
        "unit_circle_eps": "MATH.md section 5: max |c^2 + s^2 - 1| <= 10 eps",
        "residual_tau": (
            "MATH.md section 5: ||U^T A X - diag(c)||_F / (||A|| ||X||) <= tau, same for B"
        ),
        "cond_a_warn": "MATH.md section 5: cond(A) warn > 1e3 (fit cannot separate modes)",
        "cond_a_fail": "MATH.md section 5: cond(A) fail > 1e8",
        "cond_x_warn": "MATH.md section 5: cond(X) warn > 4e7",
        "mass_normalization": "MATH.md section 5: |m_gen - 1| <= 1e-4",
        "rigid_frequency_ratio": "MATH.md section 5: rigid if frequency < 1e-3 x first elastic",
    }
)


#: Names of the stored checks in the table format (schemas/table-1.yaml, ``factor_checks``),
#: by :class:`FactorChecks` attribute.
TABLE_NAMES: Mapping[str, str] = MappingProxyType(
    {
        "u_orthonormality": "orth_U",
        "v_orthonormality": "orth_V",
        "unit_circle": "cs",
        "a_residual": "resid_A",
        "b_residual": "resid_B",
        "cond_a": "cond_A",
        "cond_x": "cond_X",
        "rank_a": "rank",
        "tau": "tau",
    }
)


def threshold_values(overrides: Mapping[str, float] | None = None) -> dict[str, float]:
    """:data:`THRESHOLDS` with some keys replaced; unknown keys are an error.

    Parameters
    ----------
    overrides : mapping, optional
        Some keys of :data:`THRESHOLDS` (e.g. from a ``check`` configuration).

    Raises
    ------
    FactorArgumentError
        A key that :data:`THRESHOLDS` does not have.
    """
    th = dict(THRESHOLDS)
    if overrides is not None:
        unknown = sorted(set(overrides) - set(th))
        if unknown:
            raise FactorArgumentError(
                f"thresholds: unknown key(s) {unknown}; expected some of {sorted(th)}"
            )
        th.update({key: float(v) for key, v in overrides.items()})
    return th


@dataclasses.dataclass(frozen=True)
class FactorChecks:
    """The MATH.md section 5 quantities of one set of GSVD factors.

    Attributes
    ----------
    m, k : int
        Shape of A.
    u_orthonormality : float
        ``||U^T U - I||_F``.
    v_orthonormality : float
        ``||V^T V - I||_F``.  When V was not given, the same quantity for the normalized
        columns ``B x_i / ||B x_i||`` of the elastic columns (those V must consist of).
    unit_circle : float
        ``max |c^2 + s^2 - 1|``.
    a_residual : float
        ``||U^T A X - diag(c)||_F / (||A||_2 ||X||_2)``.
    b_residual : float
        ``||V^T B X - diag(s)||_F / (||B||_2 ||X||_2)``; when V was not given,
        ``|| (||B x_i||)_i - s ||_2 / (||B||_2 ||X||_2)``.  0 when B = 0.
    cond_a, cond_x : float
        2-norm condition numbers (inf when singular).
    rank_a : int
        Numerical rank of A (singular values above ``sigma_1 * max(m, k) * eps``).
    tau : float
        ``100 * max(m, k) * eps`` (with the default ``tau_factor``).
    v_given : bool
        Whether V was available.
    probes : int or None
        None when every quantity was computed in full.  Otherwise ``u_orthonormality`` and
        ``a_residual`` are lower bounds from this many random vectors (see
        :func:`factor_checks`), and ``cond_a``, ``rank_a`` those of ``diag(c) X^-1``.
    """

    m: int
    k: int
    u_orthonormality: float
    v_orthonormality: float
    unit_circle: float
    a_residual: float
    b_residual: float
    cond_a: float
    cond_x: float
    rank_a: int
    tau: float
    v_given: bool = True
    probes: int | None = None

    def findings(self, thresholds: Mapping[str, float] | None = None) -> list[Finding]:
        """Compare the quantities with the MATH.md section 5 thresholds.

        This is the one judgement of factors: ``build`` refuses to write, ``validate`` and
        ``check`` report, and loading a table refuses, exactly the findings of severity
        ``"error"`` listed here.

        Parameters
        ----------
        thresholds : mapping, optional
            Overrides for some keys of :data:`THRESHOLDS`; unknown keys are an error.

        Returns
        -------
        list of Finding
            Empty when every check passes; ``value`` and ``threshold`` set on each.
        """
        th = threshold_values(thresholds)
        tau = th["tau_factor"] * max(self.m, self.k) * _EPS
        out: list[Finding] = []
        probed = "" if self.probes is None else f" (at least; from {self.probes} random vectors)"

        def limit(code, severity, value, threshold, what, note=""):
            # NaN counts as a failure: a check that could not be computed did not pass.
            if not (value <= threshold):
                out.append(
                    Finding(
                        code,
                        severity,
                        f"{what} = {value:.3g}{note} exceeds {threshold:.3g}",
                        value=float(value),
                        threshold=float(threshold),
                    )
                )

        orth = th["orthonormality_tau"] * tau
        res = th["residual_tau"] * tau
        limit("u_orthonormality", "error", self.u_orthonormality, orth, "||U^T U - I||_F", probed)
        v_what = "||V^T V - I||_F" if self.v_given else "orthogonality of the columns of B X"
        limit("v_orthonormality", "error", self.v_orthonormality, orth, v_what)
        limit(
            "unit_circle",
            "error",
            self.unit_circle,
            th["unit_circle_eps"] * _EPS,
            "max |c^2 + s^2 - 1|",
        )
        limit(
            "a_residual",
            "error",
            self.a_residual,
            res,
            "||U^T A X - diag(c)||_F / (||A|| ||X||)",
            probed,
        )
        limit(
            "b_residual", "error", self.b_residual, res, "||V^T B X - diag(s)||_F / (||B|| ||X||)"
        )
        if self.rank_a != self.k:
            out.append(
                Finding(
                    "rank_a",
                    "error",
                    f"rank(A) = {self.rank_a}, expected k = {self.k}: the chosen DOFs "
                    "cannot distinguish all modes",
                    value=float(self.rank_a),
                    threshold=float(self.k),
                )
            )
        if not (self.cond_a <= th["cond_a_fail"]):
            limit("cond_a", "error", self.cond_a, th["cond_a_fail"], "cond(A)")
        else:
            limit(
                "cond_a",
                "warning",
                self.cond_a,
                th["cond_a_warn"],
                "cond(A) (the fit cannot separate the modes well)",
            )
        limit("cond_x", "warning", self.cond_x, th["cond_x_warn"], "cond(X)")
        return out

    def to_table(self) -> dict[str, float]:
        """The stored checks under their table-format names (:data:`TABLE_NAMES`), as floats."""
        return {name: float(getattr(self, attr)) for attr, name in TABLE_NAMES.items()}

    @property
    def ok(self) -> bool:
        """True when no finding of severity ``"error"`` (default thresholds)."""
        return not any(f.severity == "error" for f in self.findings())


@dataclasses.dataclass(frozen=True, eq=False)
class GsvdFactors:
    """GSVD of the pair ``(A, diag(w))``; see the module docstring for the ordering.

    Attributes
    ----------
    U : (m, k) float64
        Orthonormal columns, ``U^T A X = diag(c)``.
    c, s : (k,) float64
        Cosines and sines, ``c^2 + s^2 = 1``; rigid columns have ``c = 1, s = 0``.
    X : (k, k) float64
        Nonsingular; ``x = X y`` maps generalized to modal coordinates.
    V : (k, k) float64
        Orthogonal, ``V^T diag(w) X = diag(s)``.
    w : (k,) float64
        The weights, in the order of the columns of A (not permuted).
    checks : FactorChecks
        The section-5 quantities, computed on construction by :func:`gsvd_factors`.
    """

    U: np.ndarray
    c: np.ndarray
    s: np.ndarray
    X: np.ndarray
    V: np.ndarray
    w: np.ndarray
    checks: FactorChecks

    @property
    def n_rigid(self) -> int:
        """Number of rigid (``s == 0``) columns; they come first."""
        return int(np.count_nonzero(self.s == 0.0))

    @property
    def gamma(self) -> np.ndarray:
        """(k,) generalized singular values ``c / s`` (inf for rigid columns)."""
        with np.errstate(divide="ignore"):
            return self.c / self.s


def _check_arguments(A, w) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A)
    w = np.asarray(w)
    if A.ndim != 2:
        raise FactorArgumentError(f"A: expected a 2-D (m, k) array, found shape {A.shape}")
    if not (np.issubdtype(A.dtype, np.floating) or np.issubdtype(A.dtype, np.integer)):
        raise FactorArgumentError(f"A: expected real numbers, found dtype {A.dtype}")
    m, k = A.shape
    if k == 0:
        raise FactorArgumentError("A: expected at least one column (mode), found 0")
    if m < k:
        raise FactorArgumentError(
            f"A: expected at least as many rows (DOFs) as columns (modes), found m={m} < k={k}"
        )
    if w.shape != (k,):
        raise FactorArgumentError(f"w: expected shape ({k},) to match A's columns, found {w.shape}")
    if not (np.issubdtype(w.dtype, np.floating) or np.issubdtype(w.dtype, np.integer)):
        raise FactorArgumentError(f"w: expected real numbers, found dtype {w.dtype}")
    A = np.asarray(A, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    if not np.all(np.isfinite(A)):
        i, j = (int(v) for v in np.argwhere(~np.isfinite(A))[0])
        raise NumericalError(f"A: expected finite values, found {A[i, j]} at row {i}, column {j}")
    if not np.all(np.isfinite(w)):
        bad = int(np.flatnonzero(~np.isfinite(w))[0])
        raise NumericalError(f"w: expected finite values, found {w[bad]} at index {bad}")
    if np.any(w < 0):
        bad = int(np.flatnonzero(w < 0)[0])
        raise FactorArgumentError(f"w: expected weights >= 0, found {w[bad]} at index {bad}")
    return A, w


def _gsvd(A: np.ndarray, w: np.ndarray):
    """Kernel of :func:`gsvd_factors`; trusts its (validated, full-rank) inputs.

    numpy's LAPACK routines only (Householder QR, divide-and-conquer SVD ``gesdd``, and the
    back substitution of :func:`_solve_upper`): scipy.linalg, which the build would otherwise
    import for them, takes a fifth of a second to import, in every build and every worker.
    """
    m, k = A.shape
    rigid = np.flatnonzero(w == 0.0)
    elastic = np.flatnonzero(w > 0.0)
    # Ascending weight before the SVD: gesdd's accuracy depends on column order when the
    # weights (and so the scaled column norms) span many decades.  Stable sort keeps ties in
    # input order.
    elastic = elastic[np.argsort(w[elastic], kind="stable")]
    r, e = rigid.size, elastic.size

    U = np.empty((m, k))
    X = np.zeros((k, k))
    V = np.zeros((k, k))
    c = np.empty(k)
    s = np.empty(k)

    A_E = A[:, elastic]
    if r:
        Q_R, R_R = np.linalg.qr(A[:, rigid], mode="reduced")
        # Project twice: one pass of I - Q Q^T leaves O(eps ||A_E||) in range(Q_R).
        P_AE = A_E - Q_R @ (Q_R.T @ A_E)
        P_AE -= Q_R @ (Q_R.T @ P_AE)
        U[:, :r] = Q_R
        X[np.ix_(rigid, np.arange(r))] = _solve_upper(R_R, np.eye(r))
        V[rigid, np.arange(r)] = 1.0
        c[:r] = 1.0
        s[:r] = 0.0
    else:
        P_AE = A_E
    if e:
        w_E = w[elastic]
        U_E, sigma, Wt = np.linalg.svd(P_AE / w_E, full_matrices=False)  # gesdd
        if r:
            # The left vectors of the small singular values are the ones rounding tilts into
            # range(Q_R); one more projection keeps U's columns mutually orthogonal.
            U_E -= Q_R @ (Q_R.T @ U_E)
        hyp = np.hypot(1.0, sigma)
        s_E = 1.0 / hyp
        c_E = sigma / hyp
        X_EE = (Wt.T / w_E[:, None]) * s_E
        cols = np.arange(r, k)
        U[:, r:] = U_E
        X[np.ix_(elastic, cols)] = X_EE
        if r:
            X[np.ix_(rigid, cols)] = -_solve_upper(R_R, Q_R.T @ (A_E @ X_EE))
        V[np.ix_(elastic, cols)] = Wt.T
        c[r:] = c_E
        s[r:] = s_E
    return U, c, s, X, V


#: Seed of the random vectors of :func:`factor_checks` with ``probes``: a table gets the same
#: verdict every time it is loaded.
PROBE_SEED = 20120813


def _solve_upper(R: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``R^-1 B`` for upper-triangular ``R`` (r x r, r the few rigid columns) by back
    substitution, row by row over all of B's columns at once."""
    Y = np.array(B, dtype=np.float64)
    for i in range(R.shape[0] - 1, -1, -1):
        if i + 1 < R.shape[0]:
            Y[i] -= R[i, i + 1 :] @ Y[i + 1 :]
        Y[i] /= R[i, i]
    return Y


def factor_checks(
    A: np.ndarray,
    w: np.ndarray,
    U: np.ndarray,
    c: np.ndarray,
    s: np.ndarray,
    X: np.ndarray,
    V: np.ndarray | None = None,
    *,
    probes: int | None = None,
) -> FactorChecks:
    """Compute the MATH.md section 5 quantities of GSVD factors of ``(A, diag(w))``.

    Usable on factors read back from a file: nothing is assumed about how they were made, and
    non-finite values give NaN or infinite quantities (which every check fails), never an
    exception.

    Parameters
    ----------
    A : (m, k) float64
        Mode shapes at the chosen DOFs.
    w : (k,) float64
        Weights (``omega`` in rad/s, or ones); B = diag(w).
    U : (m, k) float64
    c, s : (k,) float64
    X : (k, k) float64
    V : (k, k) float64, optional
        When absent (tables need not store it), ``B X`` is checked for orthogonal columns of
        norms ``s`` instead, which is what the existence of an orthogonal V means.
    probes : int, optional
        Skip every ``O(m k^2)`` product (what loading a large table must not pay for).  The two
        quantities that involve ``m`` are estimated with this many random vectors ``z``:
        ``max ||E z|| / ||z||`` over the vectors, for ``E = U^T U - I`` and
        ``E = U^T A X - diag(c)`` (the latter divided by ``||A||_F ||X||_F``).  Each estimate
        is at most the full quantity, so factors that pass in full pass with probes too,
        while a wrong ``A``, ``U``, ``X`` or ``c`` fails with probability one.  ``cond_a`` and
        ``rank_a`` are those of ``diag(c) X^-1`` (which the identity makes ``U^T A``), computed
        from the singular values of ``X diag(1/c)``.  Everything of size ``k`` is computed in
        full.  The vectors come from :data:`PROBE_SEED`.

    Returns
    -------
    FactorChecks
    """
    A = np.asarray(A, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    if A.ndim != 2:
        raise FactorArgumentError(f"A: expected a 2-D (m, k) array, found shape {A.shape}")
    m, k = A.shape
    expected = {"w": (k,), "U": (m, k), "c": (k,), "s": (k,), "X": (k, k)}
    given = {"w": w, "U": U, "c": c, "s": s, "X": X}
    if V is not None:
        V = np.asarray(V, dtype=np.float64)
        expected["V"] = (k, k)
        given["V"] = V
    for name, shape in expected.items():
        if given[name].shape != shape:
            raise FactorArgumentError(
                f"{name}: expected shape {shape} for A of shape {A.shape}, "
                f"found {given[name].shape}"
            )
    whole = isinstance(probes, numbers.Integral) and not isinstance(probes, bool)
    if probes is not None and not (whole and probes >= 1):
        raise FactorArgumentError(f"probes: expected a whole number >= 1, found {probes!r}")
    return _factor_checks(A, w, U, c, s, X, V, probes)


def _factor_checks(A, w, U, c, s, X, V, probes, sv_a=None) -> FactorChecks:
    """Kernel of :func:`factor_checks`; trusts its (converted, shape-checked) inputs.
    ``sv_a``: the singular values of ``A`` when the caller has them already."""
    m, k = A.shape
    with np.errstate(all="ignore"):
        eye = np.eye(k)
        sv_x = _singular_values(X)
        cond_x = _cond(sv_x)
        norm_b = float(np.max(np.abs(w))) if k else 0.0
        unit = float(np.max(np.abs(c * c + s * s - 1.0))) if k else 0.0
        if probes is None:
            sv_a = _singular_values(A) if sv_a is None else sv_a
            norm_a = sv_a[0] if k else 0.0
            norm_x = sv_x[0] if k else 0.0
            cond_a = _cond(sv_a)
            rank_a = _rank(sv_a, max(m, k))
            u_orth = float(np.linalg.norm(U.T @ U - eye))
            a_res = np.linalg.norm(U.T @ (A @ X) - np.diag(c)) / np.float64(norm_a * norm_x)
        else:
            Z = np.random.default_rng(PROBE_SEED).standard_normal((k, int(probes)))
            zn = np.linalg.norm(Z, axis=0)
            norm_x = float(np.linalg.norm(X)) if k else 0.0
            norm_af = float(np.linalg.norm(A)) if k else 0.0
            # Singular values of diag(c) X^-1 are the reciprocals of those of X diag(1/c).
            sv_inv = _singular_values(X / c)
            sv_ca = 1.0 / sv_inv[::-1]
            cond_a = _cond(sv_inv)
            rank_a = _rank(sv_ca, max(m, k)) if np.all(np.isfinite(sv_ca)) else 0
            u_orth = float(np.max(np.linalg.norm(U.T @ (U @ Z) - Z, axis=0) / zn))
            r = np.linalg.norm(U.T @ (A @ (X @ Z)) - c[:, None] * Z, axis=0) / zn
            a_res = np.max(r) / np.float64(norm_af * norm_x)
        BX = w[:, None] * X
        if V is not None:
            v_orth = float(np.linalg.norm(V.T @ V - eye))
            b_abs = float(np.linalg.norm(V.T @ BX - np.diag(s)))
        else:
            col = np.linalg.norm(BX, axis=0)
            pos = s > 0
            Vh = BX[:, pos] / col[pos]
            v_orth = float(np.linalg.norm(Vh.T @ Vh - np.eye(Vh.shape[1])))
            b_abs = float(np.linalg.norm(col - s))
        norm_x2 = sv_x[0] if k else 0.0
        b_res = b_abs / np.float64(norm_b * norm_x2) if norm_b > 0 else b_abs
    return FactorChecks(
        m=m,
        k=k,
        u_orthonormality=u_orth,
        v_orthonormality=v_orth,
        unit_circle=unit,
        a_residual=float(a_res),
        b_residual=float(b_res),
        cond_a=cond_a,
        cond_x=cond_x,
        rank_a=rank_a,
        tau=THRESHOLDS["tau_factor"] * max(m, k) * _EPS,
        v_given=V is not None,
        probes=None if probes is None else int(probes),
    )


def _singular_values(M: np.ndarray) -> np.ndarray:
    """Singular values, largest first; NaN when M holds non-finite values (no exception)."""
    n = min(M.shape)
    if not np.all(np.isfinite(M)):
        return np.full(n, np.nan)
    try:
        return np.linalg.svd(M, compute_uv=False)
    except np.linalg.LinAlgError:
        return np.full(n, np.nan)


def _rank(sv: np.ndarray, size: int) -> int:
    """Numerical rank: singular values above ``sigma_1 * size * eps``."""
    if sv.size == 0:
        return 0
    return int(np.count_nonzero(sv > sv[0] * size * _EPS))


def _cond(sv: np.ndarray) -> float:
    if sv.size == 0:
        return 1.0
    if not np.all(np.isfinite(sv)):
        return math.nan
    if not sv[-1] > 0:
        return math.inf
    return float(sv[0] / sv[-1])


def gsvd_factors(A: np.ndarray, w: np.ndarray) -> GsvdFactors:
    """GSVD of the pair ``(A, diag(w))`` for the LSQI transition problem.

    Parameters
    ----------
    A : (m, k) float64
        Target mode shapes at the chosen DOFs (displacement units per unit generalized
        coordinate), ``m >= k``, full column rank.
    w : (k,) float64
        Weights ``>= 0``: circular frequencies ``omega`` (rad/s) for the displacement problem,
        ones for the velocity problem.  ``w == 0`` marks a rigid-body (unconstrained) column.

    Returns
    -------
    GsvdFactors
        ``U, c, s, X, V`` in the column order of the module docstring (rigid first, then
        non-increasing ``c/s``), ``w`` as given, and ``checks``.  The checks are computed but
        not enforced: call ``factors.checks.findings()`` to judge them.

    Raises
    ------
    FactorArgumentError
        A or w of the wrong shape or type, ``m < k``, or a negative weight.
    NumericalError
        Non-finite values, or A not of full column rank.
    """
    A, w = _check_arguments(A, w)
    m, k = A.shape
    sv = np.linalg.svd(A, compute_uv=False)
    tol = sv[0] * max(m, k) * _EPS
    rank = int(np.count_nonzero(sv > tol))
    if rank < k:
        raise NumericalError(
            f"A: expected full column rank {k}, found numerical rank {rank} "
            f"(singular values {sv[0]:.3g} .. {sv[-1]:.3g}); choose other DOFs or fewer modes"
        )
    U, c, s, X, V = _gsvd(A, w)
    # The singular values of A just computed are the ones the checks need (A is finite).
    checks = _factor_checks(A, w, U, c, s, X, V, None, sv)
    return GsvdFactors(
        U=frozen(U),
        c=frozen(c),
        s=frozen(s),
        X=frozen(X),
        V=frozen(V),
        w=frozen(w.copy()),
        checks=checks,
    )
