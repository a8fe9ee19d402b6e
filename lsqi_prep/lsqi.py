"""Least squares with a quadratic inequality constraint, from GSVD factors (MATH.md sections 3-4).

Solves ``min ||A x - b||  subject to  ||diag(w) x|| <= alpha`` given the factors of
:func:`lsqi_prep.gsvd.gsvd_factors`.  With ``beta = U^T b``, the constrained columns E (``s_i >
0``), ``gamma_i = c_i / s_i`` and ``p_i = gamma_i beta_i`` on E,

    x(mu) = X y(mu),   y_i = beta_i / (c_i + mu s_i^2 / c_i)   (= c_i beta_i / (c_i^2 + mu s_i^2)),
    phi(mu) = sum_E (p_i / (gamma_i^2 + mu))^2 = sum_E (s_i y_i)^2 = ||diag(w) x(mu)||^2,

and the multiplier ``mu`` satisfies ``(A^T A + mu B^T B) x = A^T b``.

Two layers, as in scipy's ``optimize._lsq``: :func:`lsqi_solve` checks its arguments and returns a
frozen :class:`LsqiResult`; :class:`SecularProblem` (and :func:`secular_solve`) is the lean kernel
a runtime calls per transition: it trusts its inputs and works on plain Python floats, which for
``k`` up to a few dozen is faster than numpy's per-call overhead.  A runtime that has many right-
hand sides of one form (``beta = W eta``) takes the sums at ``mu = 0`` from a matrix product of
the state (:meth:`SecularProblem.start_rows`) and starts the kernel there
(:meth:`SecularProblem.solve_from`); the iteration is the same.

The root-find is Newton on ``psi(mu) = 1/sqrt(phi(mu)) - 1/alpha``, concave and increasing, so
Newton from the left never overshoots; a bracket ``[lo, hi]`` starts at ``[0, ||p|| / alpha]``
and is narrowed by every evaluation, and a step that leaves it is replaced by
``max(sqrt(lo hi), lo + 0.01 (hi - lo))``.  Iteration stops when
``|sqrt(phi) - alpha| <= 1e-12 alpha``, or when the step or the bracket falls below a few ulps of
``mu``.  All tests are relative, because ``mu`` ranges over 1e-19 .. 1e9 with the units.
An evaluation of ``phi`` and ``-phi'/2`` costs five floating-point operations per constrained
column: ``D = gamma^2 + mu``, ``q = p / D``, ``q^2``, and the two sums ``q^2``, ``q^2 / D``.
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

    Attributes
    ----------
    k : int
    elastic : (n_elastic,) int
        The constrained columns E (``s > 0``), ascending.
    gamma : (n_elastic,) float64
        ``c / s`` on E.

    Notes
    -----
    Build once per target mode set (offline or at table load), then call :meth:`solve` per
    transition.  The object is not modified by :meth:`solve` and can be shared.
    """

    __slots__ = ("k", "n_elastic", "elastic", "gamma", "_gi", "_r", "_c", "_t", "_rigid_y")

    def __init__(self, c, s):
        c = np.array(c, dtype=np.float64)
        s = np.array(s, dtype=np.float64)
        self.k = int(c.size)
        self.elastic = np.flatnonzero(s > 0.0)
        self.n_elastic = int(self.elastic.size)
        self.gamma = c[self.elastic] / s[self.elastic]
        self._gi = tuple(zip(self.gamma.tolist(), self.elastic.tolist(), strict=True))
        #: gamma^2 on E: the poles of phi are at mu = -gamma^2.
        self._r = (self.gamma * self.gamma).tolist()
        self._c = c
        # y = beta / (c + mu t), t = s^2 / c (0 on rigid columns).
        self._t = np.where(s > 0.0, s * s / c, 0.0)
        # Rigid-only fit: y = beta / c on rigid columns, 0 on elastic ones.
        self._rigid_y = np.where(s > 0.0, 0.0, 1.0 / c)

    def start_rows(self, W: np.ndarray) -> np.ndarray:
        """``(3 n_elastic, n)``: for ``beta = W v``, the rows whose product with ``v`` gives,
        in three blocks, ``beta_E / gamma``, ``beta_E / gamma^2`` and ``p = gamma o beta_E``;
        the squared norms of the blocks are ``phi(0)``, ``-phi'(0) / 2`` and ``||p||^2``, the
        arguments of :meth:`solve_from` with the third block itself."""
        We = W[self.elastic]
        g = self.gamma[:, None]
        return np.vstack([We / g, We / (g * g), We * g])

    def start(self, beta: np.ndarray) -> tuple[list, float, float, float]:
        """``(p, phi(0), -phi'(0) / 2, ||p||^2)`` for one ``beta``, with ``p`` a list."""
        b = beta.tolist()
        p = []
        phi = 0.0
        d = 0.0
        pp = 0.0
        for g, i in self._gi:
            bi = b[i]
            q = bi / g
            qq = q * q
            phi += qq
            q = q / g
            d += q * q
            pi = g * bi
            p.append(pi)
            pp += pi * pi
        return p, phi, d, pp

    def solve(
        self, beta: np.ndarray, alpha: float, out: np.ndarray | None = None
    ) -> tuple[np.ndarray, float, int, int]:
        """Solve the secular equation for one right-hand side.

        Parameters
        ----------
        beta : (k,) float64
            ``U^T b`` (or ``W eta`` with the precomputed ``W = U^T S_src``).
        alpha : float
            Constraint radius, in the units of ``||diag(w) x||``.
        out : (k,) float64, optional
            Where to write ``y`` (a new array if None).

        Returns
        -------
        y : (k,) float64
            Generalized coordinates; ``x = X y`` (``out`` when given).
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
            return self._rigid(beta, out)
        return self.solve_from(beta, alpha, *self.start(beta), out=out)

    def _rigid(self, beta, out):
        y = np.multiply(self._rigid_y, beta, out=out)
        return y, (math.inf if self.n_elastic else 0.0), 0, 0

    def solve_from(
        self,
        beta: np.ndarray,
        alpha: float,
        p: list,
        phi: float,
        d: float,
        pp: float,
        out: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, int, int]:
        """:meth:`solve` started from the sums at ``mu = 0``: the same cases and iteration.

        Parameters
        ----------
        beta, alpha, out
            As for :meth:`solve`.
        p : list of float
            ``gamma o beta`` on the constrained columns, in their order.
        phi, d, pp : float
            ``phi(0)``, ``-phi'(0) / 2`` and ``||p||^2``: what :meth:`start` returns after
            ``p``, or the squared norms of the three blocks of :meth:`start_rows` times the
            state (the third block is ``p``).
        """
        if not alpha > 0.0:
            return self._rigid(beta, out)
        a2 = alpha * alpha
        if phi <= a2:
            return np.divide(beta, self._c, out=out), 0.0, 0, 1

        sqrt = math.sqrt
        # phi(mu) <= ||p||^2 / mu^2, so the root lies below this.
        hi = sqrt(pp) / alpha
        lo = 0.0
        mu = 0.0
        it = 0
        poles = self._r  # gamma^2: D = gamma^2 + mu
        ulps = _ULPS * _EPS
        tol = RTOL * alpha
        root = sqrt(phi)
        while True:
            # Newton on psi: mu += phi (sqrt(phi)/alpha - 1) / (-phi'/2).
            new = mu + phi * (root / alpha - 1.0) / d
            if not lo < new < hi:
                new = max(sqrt(lo * hi), lo + 0.01 * (hi - lo))
            if abs(new - mu) <= ulps * new:
                mu = new
                break
            mu = new
            phi = 0.0
            d = 0.0
            for r, pi in zip(poles, p, strict=True):
                e = r + mu
                q = pi / e
                qq = q * q
                phi += qq
                d += qq / e
            it += 1
            root = sqrt(phi)
            if abs(root - alpha) <= tol:
                break
            if phi > a2:
                lo = mu
            else:
                hi = mu
            if hi - lo <= ulps * hi:
                break
            if it >= MAX_ITERATIONS:
                raise NumericalError(
                    f"secular equation: no convergence in {it} iterations "
                    f"(mu in [{lo:.17g}, {hi:.17g}], alpha={alpha!r})"
                )
        return np.divide(beta, self._c + mu * self._t, out=out), mu, it, 2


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
