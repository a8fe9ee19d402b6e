"""Least squares with a quadratic inequality constraint, from GSVD factors (MATH.md sections 3-4).

Solves ``min ||A x - b||  subject to  ||diag(w) x|| <= alpha`` given the factors of
:func:`lsqi_prep.gsvd.gsvd_factors`.  With ``beta = U^T b`` and ``gamma = c / s``,

    x(mu) = X y(mu),   y_i = c_i beta_i / (c_i^2 + mu s_i^2),
    phi(mu) = sum_{s_i > 0} (s_i y_i)^2 = ||diag(w) x(mu)||^2,

and the multiplier ``mu`` satisfies ``(A^T A + mu B^T B) x = A^T b``.

Two layers, as in scipy's ``optimize._lsq``: :func:`lsqi_solve` checks its arguments and returns a
frozen :class:`LsqiResult`; :class:`SecularProblem` (and :func:`secular_solve`) is the lean kernel
a runtime calls per transition: it trusts its inputs and works on plain Python floats, which for
``k`` up to a few dozen is faster than numpy's per-call overhead.

The root-find is Newton on ``psi(mu) = 1/sqrt(phi(mu)) - 1/alpha``, concave and increasing, so
Newton from the left never overshoots; a bracket ``[lo, hi]`` starts at ``[0, ||gamma o beta||
/ alpha]`` and is narrowed by every evaluation, and a step that leaves it is replaced by
``max(sqrt(lo hi), lo + 0.01 (hi - lo))``.  Iteration stops when
``|sqrt(phi) - alpha| <= 1e-12 alpha``, or when the step or the bracket falls below a few ulps of
``mu``.  All tests are relative, because ``mu`` ranges over 1e-19 .. 1e9 with the units.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from .errors import FactorArgumentError, NumericalError

__all__ = [
    "CASES",
    "LsqiResult",
    "MAX_ITERATIONS",
    "SecularProblem",
    "lsqi_solve",
    "secular_solve",
]

_EPS = 2.220446049250313e-16
#: Relative tolerance on the constraint, ``|sqrt(phi) - alpha| <= RTOL * alpha``.
RTOL = 1e-12
#: Steps (and brackets) below this many ulps of mu end the iteration.
_ULPS = 4.0
#: A hard cap that a correct bracket never reaches; reaching it raises NumericalError.
MAX_ITERATIONS = 100
#: Case names, indexed by the kernel's case code.
CASES = ("rigid-only", "inactive", "active")


class SecularProblem:
    """Precomputed constants of the secular equation for one ``(c, s)`` pair.

    Parameters
    ----------
    c, s : (k,) float64
        GSVD cosines and sines (``c > 0``; ``s == 0`` marks a rigid column).  Not checked.

    Notes
    -----
    Build once per target mode set (offline or at table load), then call :meth:`solve` per
    transition.  The object is not modified by :meth:`solve` and can be shared.
    """

    __slots__ = ("k", "n_elastic", "_terms", "_c", "_c2", "_s2", "_rigid_y")

    def __init__(self, c, s):
        c = np.array(c, dtype=np.float64)
        s = np.array(s, dtype=np.float64)
        self.k = int(c.size)
        cl, sl = c.tolist(), s.tolist()
        # Per elastic column: (c^2, s^2, s c, gamma = c / s, index).
        self._terms = tuple(
            (ci * ci, si * si, si * ci, ci / si, i)
            for i, (ci, si) in enumerate(zip(cl, sl, strict=True))
            if si > 0.0
        )
        self.n_elastic = len(self._terms)
        self._c = c
        self._c2 = c * c
        self._s2 = s * s
        # Rigid-only fit: y = beta / c on rigid columns, 0 on elastic ones.
        self._rigid_y = np.where(s > 0.0, 0.0, 1.0 / c)

    def solve(self, beta: np.ndarray, alpha: float) -> tuple[np.ndarray, float, int, int]:
        """Solve the secular equation for one right-hand side.

        Parameters
        ----------
        beta : (k,) float64
            ``U^T b`` (or ``W eta`` with the precomputed ``W = U^T S_src``).
        alpha : float
            Constraint radius, in the units of ``||diag(w) x||``.

        Returns
        -------
        y : (k,) float64
            Generalized coordinates; ``x = X y``.
        mu : float
            Multiplier: 0 when inactive; ``inf`` in the rigid-only case when elastic columns
            exist (the constraint ``B x = 0`` holds exactly).
        iterations : int
            Evaluations of ``phi`` after ``phi(0)`` (0 unless active).
        case : int
            0 rigid-only (``alpha <= 0``), 1 inactive, 2 active; names in :data:`CASES`.

        Raises
        ------
        NumericalError
            If the iteration fails to converge in :data:`MAX_ITERATIONS` steps (not seen in
            tests; it would mean non-finite or corrupt inputs).
        """
        if not alpha > 0.0:
            return self._rigid_y * beta, (math.inf if self.n_elastic else 0.0), 0, 0
        b = beta.tolist()
        terms = []
        # phi(0), dphi = -phi'(0) / 2, and ||gamma o beta||^2 for the bracket.
        phi = 0.0
        dphi = 0.0
        gb = 0.0
        for c2, s2, sc, gam, i in self._terms:
            bi = b[i]
            p = sc * bi
            terms.append((c2, s2, p))
            q = p / c2
            qq = q * q
            phi += qq
            dphi += qq * s2 / c2
            g = gam * bi
            gb += g * g
        a2 = alpha * alpha
        if phi <= a2:
            return beta / self._c, 0.0, 0, 1

        # phi(mu) <= ||gamma o beta||^2 / mu^2, so the root lies below this.
        hi = math.sqrt(gb) / alpha
        lo = 0.0
        mu = 0.0
        it = 0
        while True:
            # Newton on psi: mu += phi (sqrt(phi)/alpha - 1) / (-phi'/2).
            new = mu + phi * (math.sqrt(phi) / alpha - 1.0) / dphi
            if not lo < new < hi:
                new = max(math.sqrt(lo * hi), lo + 0.01 * (hi - lo))
            if abs(new - mu) <= _ULPS * _EPS * new:
                mu = new
                break
            mu = new
            phi = 0.0
            dphi = 0.0
            for c2, s2, p in terms:
                d = c2 + mu * s2
                q = p / d
                qq = q * q
                phi += qq
                dphi += qq * s2 / d
            it += 1
            if abs(math.sqrt(phi) - alpha) <= RTOL * alpha:
                break
            if phi > a2:
                lo = mu
            else:
                hi = mu
            if hi - lo <= _ULPS * _EPS * hi:
                break
            if it >= MAX_ITERATIONS:
                raise NumericalError(
                    f"secular equation: no convergence in {it} iterations "
                    f"(mu in [{lo:.17g}, {hi:.17g}], alpha={alpha!r})"
                )
        return self._c * beta / (self._c2 + mu * self._s2), mu, it, 2


def secular_solve(c, s, beta, alpha) -> tuple[np.ndarray, float, int, int]:
    """One-shot form of :meth:`SecularProblem.solve`: ``SecularProblem(c, s).solve(beta, alpha)``.

    Trusts its inputs; see :class:`SecularProblem` for the meaning of the arguments and results.
    """
    return SecularProblem(c, s).solve(np.asarray(beta, dtype=np.float64), float(alpha))


@dataclasses.dataclass(frozen=True, eq=False)
class LsqiResult:
    """Solution of one LSQI problem.

    Attributes
    ----------
    x : (k,) float64
        Modal coordinates of the target mode set.
    multiplier : float
        ``mu >= 0`` with ``(A^T A + mu B^T B) x = A^T b``; 0 when inactive, ``inf`` for the
        rigid-only fit with elastic columns present.
    iterations : int
        Root-finder iterations (evaluations of ``phi`` after ``phi(0)``); 0 unless active.
    active : bool
        Whether the constraint binds (``case == "active"`` or ``"rigid-only"``).
    case : str
        ``"rigid-only"`` (``alpha <= 0``), ``"inactive"`` or ``"active"``.
    constraint : float
        ``||diag(w) x||``, computed from x.
    """

    x: np.ndarray
    multiplier: float
    iterations: int
    active: bool
    case: str
    constraint: float


def lsqi_solve(factors, b=None, alpha=None, *, beta=None) -> LsqiResult:
    """Solve ``min ||A x - b||`` subject to ``||diag(w) x|| <= alpha`` from GSVD factors.

    Parameters
    ----------
    factors : GsvdFactors
        From :func:`lsqi_prep.gsvd.gsvd_factors` (uses ``U``, ``c``, ``s``, ``X``, ``w``).
    b : (m,) float64, optional
        Right-hand side at the chosen DOFs (displacement or velocity units).
    alpha : float
        Constraint radius in the units of ``||diag(w) x||``; ``alpha <= 0`` asks for the
        rigid-only fit, ``inf`` for the unconstrained least-squares answer.
    beta : (k,) float64, keyword-only, optional
        ``U^T b`` given directly instead of b (exactly one of the two).

    Returns
    -------
    LsqiResult

    Raises
    ------
    FactorArgumentError
        Wrong types or shapes, both or neither of b and beta, alpha missing or NaN.
    NumericalError
        Non-finite b or beta.
    """
    for name in ("U", "c", "s", "X", "w"):
        if not isinstance(getattr(factors, name, None), np.ndarray):
            raise FactorArgumentError(
                f"factors: expected GSVD factors with array attribute {name!r}, "
                f"found {type(factors).__name__}"
            )
    m, k = factors.U.shape
    if (b is None) == (beta is None):
        raise FactorArgumentError(
            "b, beta: expected exactly one of them, found "
            + ("both" if b is not None else "neither")
        )
    if b is not None:
        rhs = _vector(b, "b", m)
        beta_v = factors.U.T @ rhs
    else:
        beta_v = _vector(beta, "beta", k)
    if alpha is None or isinstance(alpha, bool) or not isinstance(alpha, numbers.Real):
        raise FactorArgumentError(f"alpha: expected a real number, found {alpha!r}")
    alpha = float(alpha)
    if math.isnan(alpha):
        raise FactorArgumentError("alpha: expected a real number, found nan")

    y, mu, it, code = SecularProblem(factors.c, factors.s).solve(beta_v, alpha)
    x = factors.X @ y
    x.setflags(write=False)
    return LsqiResult(
        x=x,
        multiplier=float(mu),
        iterations=int(it),
        active=code != 1,
        case=CASES[code],
        constraint=float(np.linalg.norm(factors.w * x)),
    )


def _vector(v, name: str, n: int) -> np.ndarray:
    arr = np.asarray(v)
    if arr.shape != (n,):
        raise FactorArgumentError(f"{name}: expected shape ({n},), found {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise FactorArgumentError(f"{name}: expected real numbers, found dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise NumericalError(f"{name}: expected finite values, found {arr[bad]} at index {bad}")
    return arr
